"""Studies stored in the database, with their validated definitions (cached by digest)."""

from __future__ import annotations

from functools import lru_cache

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.errors import NotFoundError
from app.storage.models import Stimulus, Study
from app.study.study_file import StudyConfig, parse_study


@lru_cache(maxsize=64)
def _parse(study_id: str, sha256: str, blob: str) -> StudyConfig:  # noqa: ARG001 (cache key)
    import json

    return parse_study(json.loads(blob), source=f"stored study {study_id!r}")


def study_config(study: Study) -> StudyConfig:
    """The validated definition stored with ``study``."""
    import json

    return _parse(study.id, study.config_sha256, json.dumps(study.config, sort_keys=True))


def get_study(session: Session, study_id: str) -> tuple[Study, StudyConfig]:
    """The study ``study_id`` and its definition, or :class:`NotFoundError`."""
    study = session.get(Study, study_id)
    if study is None:
        raise NotFoundError(f"there is no study {study_id!r}", slug="unknown-study")
    return study, study_config(study)


def stimulus_by_name(session: Session, study_id: str, name: str) -> Stimulus:
    """The study's clip called ``name`` (``original``, ``example_walk``, ...)."""
    stim = session.scalars(
        select(Stimulus).where(Stimulus.study_id == study_id, Stimulus.name == name)
    ).one_or_none()
    if stim is None:
        raise NotFoundError(f"study {study_id!r} has no clip {name!r}", slug="unknown-clip")
    return stim
