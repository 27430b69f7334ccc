"""Experimenter pages about participants: the list, one participant's detail, exclude and
withdraw (both written to the audit log)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, Response

from app.experimenter import dashboard_data as data
from app.experimenter.audit_trail import ReadsStudyData
from app.experimenter.auth import (
    CurrentExperimenter,
)
from app.experimenter.pages import FormDep, render, see_other
from app.participant.deps import SessionDep
from app.study.catalog import get_study

router = APIRouter(tags=["experimenter"])


@router.get(
    "/dashboard/studies/{study_id}/participants",
    response_class=HTMLResponse,
    dependencies=[ReadsStudyData],
)
def show_participants(
    study_id: str, request: Request, user: CurrentExperimenter, session: SessionDep
) -> HTMLResponse:
    """Every participant of the study by pseudonymous id."""
    study, _ = get_study(session, study_id)
    rows = data.participants(session, study_id)
    return render(request, "participants.html", user, study=study, rows=rows)


@router.get(
    "/dashboard/studies/{study_id}/participants/{participant_id}",
    response_class=HTMLResponse,
    dependencies=[ReadsStudyData],
)
def show_participant(
    study_id: str,
    participant_id: str,
    request: Request,
    user: CurrentExperimenter,
    session: SessionDep,
) -> HTMLResponse:
    """Answers, timings and playback record of one participant."""
    study, _ = get_study(session, study_id)
    detail = data.participant_detail(session, study_id, participant_id)
    return render(request, "participant.html", user, study=study, p=detail)


@router.post("/dashboard/studies/{study_id}/participants/{participant_id}/exclude")
def submit_exclude(
    study_id: str,
    participant_id: str,
    user: CurrentExperimenter,
    session: SessionDep,
    form: FormDep,
) -> Response:
    """Exclude a participant (kept in the data with status excluded; logged)."""
    data.exclude_participant(
        session, study_id, participant_id, actor=user.username, reason=form.get("reason", "")
    )
    return see_other(f"/dashboard/studies/{study_id}/participants/{participant_id}")


@router.post("/dashboard/studies/{study_id}/participants/{participant_id}/withdraw")
def submit_withdraw(
    study_id: str,
    participant_id: str,
    request: Request,
    user: CurrentExperimenter,
    session: SessionDep,
    form: FormDep,
) -> Response:
    """Delete all data of a participant (typed confirmation required; logged)."""
    if form.get("confirm", "").strip() != participant_id:
        study, _ = get_study(session, study_id)
        detail = data.participant_detail(session, study_id, participant_id)
        return render(
            request,
            "participant.html",
            user,
            study=study,
            p=detail,
            error="type the participant id to confirm the withdrawal",
            status_code=422,
        )
    data.withdraw_participant(
        session, study_id, participant_id, actor=user.username, reason=form.get("reason", "")
    )
    return see_other(f"/dashboard/studies/{study_id}/participants?withdrawn={participant_id}")
