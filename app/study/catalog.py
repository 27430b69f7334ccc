"""Studies stored in the database, with their validated definitions (cached by digest)."""

from __future__ import annotations

import json
import threading
from collections import OrderedDict

from sqlalchemy import select
from sqlalchemy.orm import Session, defer

from app.errors import NotFoundError
from app.storage.models import Stimulus, Study
from app.study.study_file import StudyConfig, parse_study

_CACHE_SIZE = 64
_configs: OrderedDict[tuple[str, str], StudyConfig] = OrderedDict()
_configs_lock = threading.Lock()


def study_config(study: Study) -> StudyConfig:
    """The validated definition stored with ``study``.

    Parsed once per ``(study id, config_sha256)`` and process (the digest changes with every
    stored definition), so a request neither decodes nor validates the stored JSON again.
    """
    key = (study.id, study.config_sha256)
    with _configs_lock:
        config = _configs.get(key)
        if config is not None:
            _configs.move_to_end(key)
            return config
    stored = json.loads(json.dumps(study.config))  # a copy: the parser keeps what it is given
    config = parse_study(stored, source=f"stored study {study.id!r}")
    with _configs_lock:
        _configs[key] = config
        while len(_configs) > _CACHE_SIZE:
            _configs.popitem(last=False)
    return config


def get_study(session: Session, study_id: str) -> tuple[Study, StudyConfig]:
    """The study ``study_id`` and its definition, or :class:`NotFoundError`.

    The stored JSON columns (definition, manifest) load only when used: the definition comes
    from the cache of :func:`study_config` for a digest seen before.
    """
    study = session.get(Study, study_id, options=[defer(Study.config), defer(Study.manifest)])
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
