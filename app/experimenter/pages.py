"""The experimenter dashboard: login/logout, studies (create, recruitment, pilot mode), live
enrolment, participants (detail, exclude, withdraw), stimuli preview, the data zip and the
analysis report. Every route except the login page needs an experimenter session."""

from __future__ import annotations

import json
import secrets
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response
from starlette.concurrency import run_in_threadpool

from app.errors import AppError, NotFoundError
from app.experimenter import dashboard_data as data
from app.experimenter.auth import (
    CSRF_FIELD,
    LOGIN_CSRF_COOKIE,
    SESSION_COOKIE,
    SESSION_MAX,
    CsrfError,
    CurrentExperimenter,
    CurrentUser,
    LoginFailedError,
    TooManyAttemptsError,
    current_experimenter,
    login,
    logout,
    safe_next,
)
from app.experimenter.downloads import analysis_report, export_zip
from app.participant.deps import SessionDep, SettingsDep
from app.security import same_hash
from app.storage.models import Stimulus
from app.study.catalog import get_study

router = APIRouter(tags=["experimenter"])
api = APIRouter(
    prefix="/api/experimenter",
    tags=["experimenter"],
    dependencies=[Depends(current_experimenter)],
)
CSP = (
    "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'; "
    "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)
_HEADERS = {
    "Cache-Control": "no-store",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
}


def render(
    request: Request,
    template: str,
    user: CurrentUser | None,
    *,
    status_code: int = 200,
    **context: Any,
) -> HTMLResponse:
    """An experimenter page (no caching, no framing, scripts only from this site)."""
    html = request.app.state.templates.get_template(f"dashboard/{template}").render(
        request=request, user=user, csrf_token=user.csrf_token if user else "", **context
    )
    return HTMLResponse(
        html, status_code=status_code, headers={**_HEADERS, "Content-Security-Policy": CSP}
    )


def see_other(url: str) -> RedirectResponse:
    return RedirectResponse(url, status_code=303)


async def form_fields(request: Request) -> dict[str, str]:
    """The submitted form's text fields."""
    form = await request.form()
    return {k: v for k, v in form.items() if isinstance(v, str)}


FormDep = Annotated[dict[str, str], Depends(form_fields)]


# ---------------------------------------------------------------- login / logout


def _login_page(
    request: Request, *, next_path: str, error: str | None = None, status_code: int = 200
) -> HTMLResponse:
    token = secrets.token_urlsafe(24)
    response = render(
        request,
        "login.html",
        None,
        status_code=status_code,
        login_csrf=token,
        next_path=next_path,
        error=error,
    )
    settings = request.app.state.settings
    response.set_cookie(
        LOGIN_CSRF_COOKIE,
        token,
        httponly=True,
        samesite="strict",
        secure=settings.cookie_secure,
        path="/dashboard/login",
    )
    return response


@router.get("/dashboard/login", response_class=HTMLResponse)
def show_login(request: Request, next: str | None = None) -> HTMLResponse:
    """The experimenter login form."""
    return _login_page(request, next_path=safe_next(next))


@router.post("/dashboard/login")
def submit_login(
    request: Request, session: SessionDep, settings: SettingsDep, form: FormDep
) -> Response:
    """Check the password (rate-limited per account and address) and start a session."""
    cookie = request.cookies.get(LOGIN_CSRF_COOKIE, "")
    submitted = form.get(CSRF_FIELD, "")
    next_path = safe_next(form.get("next"))
    if not cookie or not submitted or not same_hash(cookie, submitted):
        raise CsrfError("the login form expired; reload the page and log in again")
    client = request.client.host if request.client else "unknown"
    try:
        result = login(
            session, settings, form.get("username", ""), form.get("password", ""), client=client
        )
    except (LoginFailedError, TooManyAttemptsError) as exc:
        return _login_page(request, next_path=next_path, error=exc.detail, status_code=exc.status)
    response = see_other(next_path)
    response.set_cookie(
        SESSION_COOKIE,
        result.token,
        max_age=int(SESSION_MAX.total_seconds()),
        httponly=True,
        samesite="strict",
        secure=settings.cookie_secure,
        path="/",
    )
    response.delete_cookie(LOGIN_CSRF_COOKIE, path="/dashboard/login")
    return response


@router.post("/dashboard/logout")
def submit_logout(
    request: Request, user: CurrentExperimenter, session: SessionDep, settings: SettingsDep
) -> Response:
    """End the session."""
    del user
    logout(session, settings, request.cookies.get(SESSION_COOKIE, ""))
    response = see_other("/dashboard/login")
    response.delete_cookie(SESSION_COOKIE, path="/")
    return response


# ---------------------------------------------------------------- studies


@router.get("/dashboard", response_class=HTMLResponse)
def show_dashboard(
    request: Request, user: CurrentExperimenter, session: SessionDep
) -> HTMLResponse:
    """The studies, with a form to create one from a study file."""
    studies = data.list_studies(session)
    summaries = [(s, data.enrolment(session, s.id)) for s in studies]
    return render(request, "index.html", user, summaries=summaries)


@router.post("/dashboard/studies")
async def create_study(
    request: Request, user: CurrentExperimenter, session: SessionDep, settings: SettingsDep
) -> Response:
    """Create a study from an uploaded study file (TOML) and generate its stimuli."""
    form = await request.form()
    upload = form.get("study_file")
    text, filename = form.get("study_text"), "study.toml"
    if upload is not None and not isinstance(upload, str):
        raw = await upload.read()
        filename = upload.filename or filename
        if raw:
            text = raw.decode("utf-8", errors="replace")
    if not isinstance(text, str) or not text.strip():
        return _index_error(request, user, session, "choose a study file (TOML) to upload")
    builder = getattr(request.app.state, "stimulus_builder", None)
    try:
        # generating the stimuli takes seconds: off the event loop that serves participants
        study, _ = await run_in_threadpool(
            data.create_study,
            session,
            settings,
            text,
            actor=user.username,
            filename=filename,
            builder=builder,
        )
    except AppError as exc:
        session.rollback()
        return _index_error(request, user, session, exc.detail, exc.status)
    return see_other(f"/dashboard/studies/{study.id}")


def _index_error(
    request: Request, user: CurrentUser, session: Any, message: str, status_code: int = 422
) -> HTMLResponse:
    studies = data.list_studies(session)
    summaries = [(s, data.enrolment(session, s.id)) for s in studies]
    return render(
        request, "index.html", user, summaries=summaries, error=message, status_code=status_code
    )


@router.get("/dashboard/studies/{study_id}", response_class=HTMLResponse)
def show_study(
    study_id: str, request: Request, user: CurrentExperimenter, session: SessionDep
) -> HTMLResponse:
    """Live enrolment of one study (updates itself by polling the JSON endpoint)."""
    study, config = get_study(session, study_id)
    numbers = data.enrolment(session, study_id)
    return render(
        request,
        "study.html",
        user,
        study=study,
        config=config,
        numbers=numbers,
    )


@router.post("/dashboard/studies/{study_id}/recruitment")
def submit_recruitment(
    study_id: str, user: CurrentExperimenter, session: SessionDep, form: FormDep
) -> Response:
    """Open or close recruitment."""
    data.set_recruitment(session, study_id, open_=form.get("state") == "open", actor=user.username)
    return see_other(f"/dashboard/studies/{study_id}")


@router.post("/dashboard/studies/{study_id}/pilot")
def submit_pilot(
    study_id: str, user: CurrentExperimenter, session: SessionDep, form: FormDep
) -> Response:
    """Switch pilot mode on or off."""
    data.set_pilot_mode(session, study_id, on=form.get("state") == "on", actor=user.username)
    return see_other(f"/dashboard/studies/{study_id}")


@api.get("/studies/{study_id}/enrolment")
def read_enrolment(study_id: str, session: SessionDep) -> JSONResponse:
    """Live enrolment numbers (polled by the dashboard)."""
    return JSONResponse(data.enrolment(session, study_id), headers={"Cache-Control": "no-store"})


# ---------------------------------------------------------------- participants


@router.get("/dashboard/studies/{study_id}/participants", response_class=HTMLResponse)
def show_participants(
    study_id: str, request: Request, user: CurrentExperimenter, session: SessionDep
) -> HTMLResponse:
    """Every participant of the study by pseudonymous id."""
    study, _ = get_study(session, study_id)
    rows = data.participants(session, study_id)
    return render(request, "participants.html", user, study=study, rows=rows)


@router.get("/dashboard/studies/{study_id}/participants/{participant_id}")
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


@router.get("/dashboard/audit", response_class=HTMLResponse)
def show_audit(request: Request, user: CurrentExperimenter, session: SessionDep) -> HTMLResponse:
    """The audit log (withdrawals, exclusions, switches)."""
    return render(request, "audit.html", user, entries=data.audit_entries(session))


# ---------------------------------------------------------------- data out


@router.get("/dashboard/studies/{study_id}/download.zip")
def download_zip(
    study_id: str, user: CurrentExperimenter, session: SessionDep, include_pilot: bool = False
) -> Response:
    """Responses and participants (CSV + JSON), codebook, study file, manifest, README."""
    del user
    blob = export_zip(session, study_id, include_pilot=include_pilot)
    return Response(
        blob,
        media_type="application/zip",
        headers={
            "Content-Disposition": f'attachment; filename="{study_id}-data.zip"',
            "Cache-Control": "no-store",
        },
    )


@router.get("/dashboard/studies/{study_id}/report", response_class=HTMLResponse)
def show_report(
    study_id: str, request: Request, user: CurrentExperimenter, session: SessionDep
) -> HTMLResponse:
    """The analysis package's report on the current data."""
    study, _ = get_study(session, study_id)
    report = analysis_report(session, study_id)
    if report.html is None:
        return render(
            request, "report.html", user, study=study, error=report.error, n=report.n_responses
        )
    # The report is self-contained (inline styles, data: images) and has no scripts.
    return HTMLResponse(
        report.html,
        headers={
            **_HEADERS,
            "Content-Security-Policy": "default-src 'none'; img-src data:; "
            "style-src 'unsafe-inline'; frame-ancestors 'none'",
        },
    )


# ---------------------------------------------------------------- stimuli


@router.get("/dashboard/studies/{study_id}/stimuli", response_class=HTMLResponse)
def show_stimuli(
    study_id: str, request: Request, user: CurrentExperimenter, session: SessionDep
) -> HTMLResponse:
    """The study's clips (preview in the player), what each shows, and the manifest."""
    from sqlalchemy import select

    study, _ = get_study(session, study_id)
    clips = list(
        session.scalars(
            select(Stimulus).where(Stimulus.study_id == study_id).order_by(Stimulus.name)
        )
    )
    return render(
        request,
        "stimuli.html",
        user,
        study=study,
        clips=clips,
        images=(study.manifest or {}).get("cost_matrix_images", {}),
        manifest_json=json.dumps(study.manifest, indent=2),
    )


@api.get("/studies/{study_id}/cost-matrix/{weights}.png")
def read_cost_matrix_image(
    study_id: str, weights: str, session: SessionDep, settings: SettingsDep
) -> Response:
    """The stimulus pair's cost-matrix image under one weight set, chosen cells marked."""
    study, _ = get_study(session, study_id)
    images = (study.manifest or {}).get("cost_matrix_images", {})
    if weights not in images:
        raise NotFoundError(
            f"study {study_id!r} has no cost-matrix image for weights {weights!r}",
            slug="unknown-image",
        )
    path = settings.stimuli_dir / study_id / str(images[weights]["file"])
    try:
        blob = path.read_bytes()
    except FileNotFoundError as exc:
        raise NotFoundError(
            f"the cost-matrix image {path.name!r} is missing on the server",
            slug="image-file-missing",
        ) from exc
    return Response(blob, media_type="image/png", headers={"Cache-Control": "private, no-store"})


@api.get("/studies/{study_id}/clips/{clip_id}")
def read_study_clip(
    study_id: str, clip_id: str, session: SessionDep, settings: SettingsDep
) -> Response:
    """Any clip of a study, for the experimenter's preview."""
    stim = session.get(Stimulus, clip_id)
    if stim is None or stim.study_id != study_id:
        raise NotFoundError(f"study {study_id!r} has no clip {clip_id!r}", slug="unknown-clip")
    path = settings.stimuli_dir / study_id / stim.file_name
    try:
        blob = path.read_bytes()
    except FileNotFoundError as exc:
        raise NotFoundError(
            f"the data of clip {clip_id!r} is missing on the server", slug="clip-file-missing"
        ) from exc
    return Response(blob, media_type="application/json", headers={"Cache-Control": "no-store"})
