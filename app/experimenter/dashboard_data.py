"""What the experimenter dashboard shows and does: enrolment per group and status, balance,
completions over time, durations, playback problems; participants; exclusion, withdrawal
(deletes the participant's data, audit-logged); recruitment and pilot switches; new studies.

Services take a ``Session`` (no FastAPI types), so the CLI and tests call them directly."""

from __future__ import annotations

import statistics
import tomllib
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

from sqlalchemy import ColumnElement, func, or_, select
from sqlalchemy.orm import Session

from app.errors import ConflictError, InvalidResponseError, NotFoundError
from app.experimenter.audit_trail import mark_written
from app.participant.assignment import group_counts
from app.participant.target import target_reached
from app.settings import Settings
from app.storage.models import (
    Assignment,
    AuditEntry,
    Participant,
    Playback,
    PlayStart,
    Response,
    ScreeningAnswer,
    Stimulus,
    Study,
    utcnow,
)
from app.study.catalog import get_study
from app.study.exits import EXPERIMENTER_REASON
from app.study.export import reported_status
from app.study.flow import Step
from app.study.motion_sources import StudySourceError
from app.study.playback_summary import play_summaries
from app.study.seeding import Builder, seed_study
from app.study.study_file import StudyConfig, StudyFileError, parse_study
from stimuli.errors import StimuliError

STATUSES: tuple[str, ...] = ("started", "in_progress", "completed", "abandoned", "excluded")


def audit(
    session: Session,
    actor: str,
    action: str,
    *,
    study_id: str | None = None,
    subject: str | None = None,
    detail: dict[str, Any] | None = None,
) -> AuditEntry:
    """Add an audit-log row (committed by the caller's transaction); the request's generic
    row of :mod:`app.experimenter.audit_trail` is then left out."""
    mark_written()
    entry = AuditEntry(
        actor=actor, action=action, study_id=study_id, subject=subject, detail=detail or {}
    )
    session.add(entry)
    return entry


def list_studies(session: Session) -> list[Study]:
    """Every study, newest first."""
    return list(session.scalars(select(Study).order_by(Study.created_at.desc(), Study.id)))


def _iso(value: datetime | None) -> str | None:
    return None if value is None else value.isoformat(timespec="seconds").replace("+00:00", "Z")


def enrolment(session: Session, study_id: str, *, now: datetime | None = None) -> dict[str, Any]:
    """The live enrolment numbers of a study (JSON-ready; pilot sessions counted apart)."""
    study, config = get_study(session, study_id)
    now = now or utcnow()
    timeout = timedelta(minutes=config.abandonment_timeout_minutes)
    columns = (
        Participant.id,
        Participant.group,
        Participant.status,
        Participant.last_seen_at,
        Participant.pilot,
        Participant.started_at,
        Participant.completed_at,
    )  # rows, not objects: polled every 2 s while hundreds take part
    people = session.execute(select(*columns).where(Participant.study_id == study_id)).all()
    real = [p for p in people if not p.pilot]
    groups: dict[str, dict[str, int]] = {}
    design = config.design()
    for g in design:
        counts = dict.fromkeys(STATUSES, 0)
        for p in real:
            if p.group == g.number:
                counts["started"] += 1
                counts[reported_status(p, now, timeout)] += 1
        groups[str(g.number)] = counts
    balance = group_counts(
        session, study_id, now=now, timeout=timeout, groups=[g.number for g in design]
    )
    completed = sorted(
        p.completed_at for p in real if p.status == "completed" and p.completed_at is not None
    )
    durations = [
        (p.completed_at - p.started_at).total_seconds()
        for p in real
        if p.status == "completed" and p.completed_at is not None
    ]
    drops = session.execute(
        select(Playback.participant_id, Playback.frames_dropped, Playback.frames_drawn)
        .join(Participant, Participant.id == Playback.participant_id)
        .where(Participant.study_id == study_id, Participant.pilot.is_(False))
    ).all()
    problem_ids = sorted({pid for pid, dropped, _ in drops if dropped > 0})
    drawn = sum(d for _, _, d in drops)
    dropped = sum(d for _, d, _ in drops)
    return {
        "study_id": study_id,
        "as_of": _iso(now),
        "recruitment_open": study.recruitment_open,
        "pilot_mode": study.pilot_mode,
        "groups": groups,
        "orders": {str(g.number): g.order for g in design},
        "pair_orders": {str(g.number): list(g.pair_order) for g in design},
        "balance": {str(k): v for k, v in balance.items()},
        "imbalance": max(balance.values()) - min(balance.values()),
        "completions": [
            {"at": _iso(t), "n": k + 1} for k, t in enumerate(completed) if t is not None
        ],
        "median_duration_s": statistics.median(durations) if durations else None,
        "playback": {
            "records": len(drops),
            "frames_drawn": drawn,
            "frames_dropped": dropped,
            "dropped_fraction": dropped / (drawn + dropped) if drawn + dropped else 0.0,
            "participants_with_drops": problem_ids,
            "participants_flagged": sorted(
                pid
                for pid, summary in play_summaries(session, [p.id for p in real]).items()
                if summary.flag_partial_plays or summary.flag_dropped_frames
            ),
        },
        "pilot_sessions": len(people) - len(real),
        "total": len(real),
        "state": study.state,
        "target_n": study.target_n,
        "completed": len(completed),
        "target_reached": target_reached(session, study, config),
    }


def participants(
    session: Session,
    study_id: str,
    *,
    now: datetime | None = None,
    query: str = "",
    label_hash: str | None = None,
) -> list[dict[str, Any]]:
    """One summary per participant with the recruiter ids and playback flags, newest first;
    ``query`` keeps those whose id or recruiter ids contain it (or whose recruiter id hashes
    to ``label_hash``: studies that keep only the hash)."""
    _, config = get_study(session, study_id)
    now = now or utcnow()
    timeout = timedelta(minutes=config.abandonment_timeout_minutes)
    answered = dict(
        session.execute(
            select(Response.participant_id, func.count())
            .join(Participant, Participant.id == Response.participant_id)
            .where(Participant.study_id == study_id)
            .group_by(Response.participant_id)
        ).all()
    )
    stmt = select(Participant).where(Participant.study_id == study_id)
    if query:
        literal = query.lower().replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
        needle = f"%{literal}%"  # the query's % and _ are literal characters, not wildcards
        matches: list[ColumnElement[bool]] = [
            func.lower(column).like(needle, escape="\\")
            for column in (
                Participant.id,
                Participant.prolific_pid,
                Participant.prolific_study_id,
                Participant.prolific_session_id,
                Participant.participant_label,
            )
        ]
        if label_hash is not None:
            matches.append(Participant.recruiter_label_hash == label_hash)
        stmt = stmt.where(or_(*matches))
    rows = list(session.scalars(stmt.order_by(Participant.started_at.desc(), Participant.id)))
    plays = play_summaries(session, [p.id for p in rows])
    return [
        {
            "id": p.id,
            "group": p.group,
            "order": p.order,
            "status": reported_status(p, now, timeout),
            "step": p.step,
            "pilot": p.pilot,
            "started_at": _iso(p.started_at),
            "completed_at": _iso(p.completed_at),
            "answers": int(answered.get(p.id, 0)),
            "recruiter_id": p.prolific_pid or p.participant_label,
            "prolific_session_id": p.prolific_session_id,
            "browser_switches": p.browser_switches,
            "flag_partial_plays": plays[p.id].flag_partial_plays,
            "flag_dropped_frames": plays[p.id].flag_dropped_frames,
        }
        for p in rows
    ]


def study_participant(session: Session, study_id: str, participant_id: str) -> Participant:
    """The participant ``participant_id`` of study ``study_id``; NotFoundError if there is none."""
    p = session.get(Participant, participant_id)
    if p is None or p.study_id != study_id:
        raise NotFoundError(
            f"study {study_id!r} has no participant {participant_id!r}",
            slug="unknown-participant",
        )
    return p


def participant_detail(
    session: Session, study_id: str, participant_id: str, *, now: datetime | None = None
) -> dict[str, Any]:
    """Everything stored about one participant: answers, timings, playbacks, screening."""
    _, config = get_study(session, study_id)
    p = study_participant(session, study_id, participant_id)
    now = now or utcnow()
    timeout = timedelta(minutes=config.abandonment_timeout_minutes)
    labels = {
        s.id: s.label
        for s in session.scalars(select(Stimulus).where(Stimulus.study_id == study_id))
    }
    answers = [
        {
            "step": r.step,
            "item_id": r.item_id,
            "item_kind": r.item_kind,
            "position": r.position,
            "stimulus": labels.get(r.stimulus_id or "", ""),
            "rating": r.rating,
            "rating_raw": r.rating_raw,
            "rt_ms": r.rt_ms,
            "answered_at": _iso(r.answered_at),
        }
        for r in session.scalars(
            select(Response).where(Response.participant_id == p.id).order_by(Response.id)
        )
    ]
    playbacks = [
        {
            "step": pb.step,
            "stimulus": labels.get(pb.stimulus_id, ""),
            "frames_drawn": pb.frames_drawn,
            "frames_dropped": pb.frames_dropped,
            "complete": pb.complete,
            "started_at": _iso(pb.started_at),
            "ended_at": _iso(pb.ended_at),
            "duration_s": (pb.ended_at - pb.started_at).total_seconds(),
            "screen": pb.screen,
        }
        for pb in session.scalars(
            select(Playback).where(Playback.participant_id == p.id).order_by(Playback.id)
        )
    ]
    screening = [
        {"question": a.question_id, "answer": a.answer, "excludes": a.excludes}
        for a in session.scalars(
            select(ScreeningAnswer).where(ScreeningAnswer.participant_id == p.id)
        )
    ]
    assignment = session.scalars(
        select(Assignment).where(Assignment.participant_id == p.id)
    ).one_or_none()
    duration = (p.completed_at - p.started_at).total_seconds() if p.completed_at else None
    return {
        "id": p.id,
        "group": p.group,
        "order": p.order,
        "status": reported_status(p, now, timeout),
        "step": p.step,
        "pilot": p.pilot,
        "started_at": _iso(p.started_at),
        "last_seen_at": _iso(p.last_seen_at),
        "completed_at": _iso(p.completed_at),
        "duration_s": duration,
        "exclusion_reason": p.exclusion_reason,
        "assignment_reason": assignment.reason if assignment else "",
        "recruiter_source": p.recruiter_source,
        "prolific_pid": p.prolific_pid,
        "prolific_study_id": p.prolific_study_id,
        "prolific_session_id": p.prolific_session_id,
        "participant_label": p.participant_label,
        "browser_switches": p.browser_switches,
        "excluded_by_experimenter": p.status == "excluded"
        and (p.exclusion_reason or "").startswith(EXPERIMENTER_REASON),
        "play_starts": [
            {"step": s.step, "after_reload": s.after_reload, "at": _iso(s.received_at)}
            for s in session.scalars(
                select(PlayStart).where(PlayStart.participant_id == p.id).order_by(PlayStart.id)
            )
        ],
        "flags": play_summaries(session, [p.id])[p.id],
        "user_agent": p.user_agent,
        "answers": answers,
        "playbacks": playbacks,
        "screening": screening,
    }


def exclude_participant(
    session: Session, study_id: str, participant_id: str, *, actor: str, reason: str
) -> Participant:
    """Mark a participant excluded (kept in the data with status ``excluded``); audit-logged."""
    p = study_participant(session, study_id, participant_id)
    reason = reason.strip()[:500]
    if not reason:
        raise InvalidResponseError(
            "give a reason for the exclusion",
            errors=[{"field": "reason", "message": "required", "given": ""}],
        )
    if p.status == "excluded":
        raise ConflictError(f"participant {p.id!r} is already excluded", slug="already-excluded")
    previous, previous_step = p.status, p.step
    p.status = "excluded"
    if p.step != Step.done.value:
        p.step = Step.excluded.value  # an in-progress session ends here
    p.excluded_at = utcnow()
    p.exclusion_reason = EXPERIMENTER_REASON + reason
    audit(
        session,
        actor,
        "exclude",
        study_id=study_id,
        subject=p.id,
        detail={"reason": reason, "previous_status": previous, "previous_step": previous_step},
    )
    session.commit()
    return p


def withdraw_participant(
    session: Session, study_id: str, participant_id: str, *, actor: str, reason: str = ""
) -> dict[str, Any]:
    """Delete every row of a participant (answers, playbacks, screening, assignment); the
    audit log keeps only the pseudonymous id, the group and the counts deleted."""
    p = study_participant(session, study_id, participant_id)
    counts = {
        name: int(
            session.scalar(
                select(func.count()).select_from(model).where(model.participant_id == p.id)
            )
            or 0
        )
        for name, model in (
            ("responses", Response),
            ("playbacks", Playback),
            ("screening_answers", ScreeningAnswer),
        )
    }
    detail: dict[str, Any] = {
        "group": p.group,
        "status": p.status,
        "pilot": p.pilot,
        "deleted": counts,
        "reason": reason.strip()[:500],
    }
    session.delete(p)  # the foreign keys cascade to every row that refers to the participant
    audit(session, actor, "withdraw", study_id=study_id, subject=p.id, detail=detail)
    session.commit()
    return detail


def set_recruitment(session: Session, study_id: str, *, open_: bool, actor: str) -> Study:
    """Open or close recruitment (closed: the study link refuses new participants); a draft
    opens only by being launched, and a study whose target is met only with a higher target."""
    study, config = get_study(session, study_id)
    if study.state == "draft":
        raise ConflictError(
            f"study {study_id!r} is a draft; launch it to open recruitment", slug="draft"
        )
    if open_ and target_reached(session, study, config):
        raise ConflictError(
            f"study {study_id!r} has reached its target of {study.target_n} completed "
            "participants; raise the target to recruit more",
            slug="target-reached",
        )
    study.recruitment_open = open_
    audit(session, actor, "recruitment", study_id=study_id, detail={"open": open_})
    session.commit()
    return study


def set_pilot_mode(session: Session, study_id: str, *, on: bool, actor: str) -> Study:
    """Pilot mode on: new sessions are marked pilot (left out of balance and exports)."""
    study, _ = get_study(session, study_id)
    study.pilot_mode = on
    audit(session, actor, "pilot_mode", study_id=study_id, detail={"on": on})
    session.commit()
    return study


def audit_entries(session: Session, *, limit: int = 200) -> list[AuditEntry]:
    """The newest audit-log rows."""
    return list(session.scalars(select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)))


def create_study(
    session: Session,
    settings: Settings,
    text: str,
    *,
    actor: str,
    filename: str = "study.toml",
    builder: Builder | None = None,
) -> tuple[Study, StudyConfig]:
    """Validate a study file's TOML text, store it under ``data_dir/studies`` and seed it
    with its stimuli, as a draft (preview it, then launch it); a study id already in use is
    a conflict."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidResponseError(
            f"{filename}: not valid TOML: {exc}", slug="bad-study-file"
        ) from exc
    try:
        config = parse_study(data, source=filename, text=text)
    except StudyFileError as exc:
        raise InvalidResponseError(str(exc), slug="bad-study-file") from exc
    if session.get(Study, config.id) is not None:
        raise ConflictError(f"there is already a study {config.id!r}", slug="study-exists")
    directory = settings.data_dir / "studies"
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{config.id}.toml"
    path.write_text(text, encoding="utf-8")
    try:  # relative paths in the file (BVH, weights, a stimulus set) resolve against `path`
        study, _ = seed_study(session, settings, config, source_path=Path(path), builder=builder)
    except (StudySourceError, StimuliError) as exc:
        session.rollback()
        path.unlink(missing_ok=True)
        raise InvalidResponseError(
            f"{filename}: cannot make the study's clips: {exc}", slug="bad-study-file"
        ) from exc
    study.state, study.recruitment_open = "draft", False  # recruitment opens at launch
    audit(session, actor, "create_study", study_id=config.id, detail={"file": filename})
    session.commit()
    return study, config
