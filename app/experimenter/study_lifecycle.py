"""A study's life on the dashboard: saved as a **draft** (clips generated, not recruiting,
editable, previewable as a participant in pilot mode), then **launched** (recruitment opens
only then); copied into a new draft; a target sample size after which recruitment closes
itself (:mod:`app.participant.target`). Every action is audit-logged.

A draft's definition is written as a TOML study file under ``data_dir/studies`` (the same
place an uploaded file goes), so the data zip carries it like any other study file."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import tomli_w
from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from app.errors import ConflictError, InvalidResponseError
from app.experimenter.dashboard_data import audit
from app.experimenter.jobs import job
from app.experimenter.study_forms import paper_template, stimulus_set_path
from app.participant.target import checked_target, close_when_target_reached
from app.settings import Settings
from app.storage.models import Participant, Stimulus, Study
from app.study.catalog import get_study
from app.study.motion_sources import StudySourceError
from app.study.seeding import Builder, GeneratedStimuli, add_stimuli, generate_stimuli
from app.study.study_file import StudyConfig, StudyFileError, parse_study
from stimuli.errors import StimuliError

logger = logging.getLogger(__name__)


def validated(data: dict[str, Any], *, source: str) -> StudyConfig:
    """``data`` as a study definition; InvalidResponseError naming each wrong field."""
    try:
        return parse_study(data, source=source)
    except StudyFileError as exc:
        raise InvalidResponseError(str(exc), slug="bad-study-file") from exc


def _studies_dir(settings: Settings) -> Path:
    """Where dashboard study files live; their relative paths (``../library/x.bvh``,
    ``../stimulus_sets/j_.../manifest.json``) resolve against it."""
    return settings.data_dir / "studies"


def _generate(settings: Settings, config: StudyConfig, builder: Builder | None) -> GeneratedStimuli:
    try:
        return generate_stimuli(
            settings, config.id, config, builder=builder, base_dir=_studies_dir(settings)
        )
    except (StudySourceError, StimuliError) as exc:
        raise InvalidResponseError(
            f"cannot make the study's clips: {exc}", slug="bad-study-file"
        ) from exc


def _write_study_file(settings: Settings, config: StudyConfig) -> Path:
    directory = _studies_dir(settings)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{config.id}.toml"
    body = config.model_dump(mode="json", exclude_none=True)
    header = f"# Study {config.id!r}, made on the dashboard (transition-study).\n"
    path.write_text(header + tomli_w.dumps(body), encoding="utf-8")
    return path


def save_draft(
    session: Session,
    settings: Settings,
    data: dict[str, Any],
    *,
    actor: str,
    target_n: int | None = None,
    builder: Builder | None = None,
    action: str = "create_draft",
    detail: dict[str, Any] | None = None,
) -> Study:
    """Validate ``data``, generate its clips and store it as a draft (recruitment closed)."""
    config = validated(data, source="the study form")
    target_n = checked_target(target_n, config)
    if session.get(Study, config.id) is not None:
        raise ConflictError(f"there is already a study {config.id!r}", slug="study-exists")
    session.commit()  # no write lock held while the clips are generated
    generated = _generate(settings, config, builder)
    path = _write_study_file(settings, config)
    if session.get(Study, config.id) is not None:  # made meanwhile by someone else
        raise ConflictError(f"there is already a study {config.id!r}", slug="study-exists")
    study = Study(
        id=config.id,
        title=config.title,
        config=config.model_dump(mode="json"),
        config_sha256=config.sha256(),
        source_path=str(path),
        manifest={},
        state="draft",
        recruitment_open=False,
        pilot_mode=False,
        target_n=target_n,
    )
    add_stimuli(session, study, generated)
    audit(session, actor, action, study_id=config.id, detail=detail or {})
    session.commit()
    return study


def update_draft(
    session: Session,
    settings: Settings,
    study_id: str,
    data: dict[str, Any],
    *,
    actor: str,
    target_n: int | None = None,
    builder: Builder | None = None,
) -> Study:
    """Replace a draft's definition and clips; its preview sessions are deleted with the old
    clips (they watched those)."""
    study, _ = get_study(session, study_id)
    _require_draft(study)
    config = validated(data, source="the study form")
    if config.id != study_id:
        raise InvalidResponseError(
            f"a draft keeps its id ({study_id!r}); copy the study to get one with another id",
            errors=[{"field": "id", "message": "cannot change", "given": config.id}],
            slug="id-changed",
        )
    target_n = checked_target(target_n, config)
    session.commit()
    generated = _generate(settings, config, builder)
    study, _ = get_study(session, study_id)
    _require_draft(study)
    old_files = list(
        session.scalars(select(Stimulus.file_name).where(Stimulus.study_id == study_id))
    )
    # a draft's sessions are all previews (pilot): they watched the old clips
    previews = list(session.scalars(select(Participant).where(Participant.study_id == study_id)))
    for participant in previews:
        session.delete(participant)
    session.flush()
    session.execute(delete(Stimulus).where(Stimulus.study_id == study_id))
    study.config = config.model_dump(mode="json")
    study.config_sha256 = config.sha256()
    study.title = config.title
    study.target_n = target_n
    study.source_path = str(_write_study_file(settings, config))
    add_stimuli(session, study, generated)
    audit(
        session, actor, "edit_draft", study_id=study_id, detail={"previews_deleted": len(previews)}
    )
    session.commit()
    for name in old_files:
        (settings.stimuli_dir / study_id / name).unlink(missing_ok=True)
    return study


def copy_study(
    session: Session,
    settings: Settings,
    study_id: str,
    new_id: str,
    *,
    actor: str,
    builder: Builder | None = None,
) -> Study:
    """A new draft with ``study_id``'s whole definition (and target) under ``new_id``."""
    study, config = get_study(session, study_id)
    data = {**config.model_dump(mode="json", exclude_none=True), "id": new_id}
    return save_draft(
        session,
        settings,
        data,
        actor=actor,
        target_n=study.target_n,
        builder=builder,
        action="copy_study",
        detail={"from": study_id},
    )


def draft_from_stimulus_set(
    session: Session,
    settings: Settings,
    job_id: str,
    *,
    actor: str,
    builder: Builder | None = None,
) -> Study:
    """A draft over the paper's template showing a finished stimulus-set job's clips (its
    fitted weights against the original ones); the draft already made from it, if any."""
    row = job(session, job_id)
    if row.kind != "stimuli" or row.status != "done":
        raise ConflictError(
            f"job {job_id!r} is not a finished stimulus-set job ({row.kind}, {row.status})",
            slug="not-a-stimulus-set",
        )
    study_id = "set-" + job_id.removeprefix("j_")
    existing = session.get(Study, study_id)
    if existing is not None:
        return existing
    motions = " into ".join(
        str(m) for m in (row.params.get("motion"), row.params.get("second_motion")) if m
    )
    data = {
        **paper_template(),
        "id": study_id,
        "title": f"Transitions in {motions or 'a stimulus set'} (stimulus set {job_id})",
        "stimuli": stimulus_set_path(job_id),
        "pairs": [],
    }
    return save_draft(
        session,
        settings,
        data,
        actor=actor,
        builder=builder,
        action="create_draft",
        detail={"stimulus_set": job_id},
    )


def launch(session: Session, study_id: str, *, actor: str) -> Study:
    """Make a draft a launched study: recruitment opens, pilot mode is off."""
    study, _ = get_study(session, study_id)
    _require_draft(study)
    study.state = "launched"
    study.recruitment_open = True
    study.pilot_mode = False
    audit(session, actor, "launch", study_id=study_id, detail={"target_n": study.target_n})
    session.commit()
    return study


def set_target(session: Session, study_id: str, target_n: int | None, *, actor: str) -> Study:
    """Set or clear the target sample size; a target already met closes recruitment now."""
    study, config = get_study(session, study_id)
    study.target_n = checked_target(target_n, config)
    audit(session, actor, "target_n", study_id=study_id, detail={"target_n": study.target_n})
    if study.state == "launched":
        close_when_target_reached(session, study_id, config)
    session.commit()
    return study


def _require_draft(study: Study) -> None:
    if study.state != "draft":
        raise ConflictError(
            f"study {study.id!r} is launched; only a draft can be edited or launched (copy it "
            "to change its definition)",
            slug="not-a-draft",
        )
