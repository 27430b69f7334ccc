"""The study lifecycle on PostgreSQL: a target N closes recruitment itself even when the two
last participants finish at the same moment (the study row is locked when one completes)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import pytest

from app.experimenter.study_lifecycle import set_target
from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.models import AuditEntry, Study

pytestmark = pytest.mark.pg


def test_simultaneous_last_completions_close_recruitment(
    pg_settings: Settings,
    prepare_db: Callable[[Settings], Any],
    app_client: Callable[[Settings], Any],
    make_bot: Callable[[Any], Any],
) -> None:
    prepare_db(pg_settings)
    engine = make_engine(pg_settings)
    factory = make_sessionmaker(engine)
    with factory() as session:
        set_target(session, "demo", 2, actor="alice")
    with app_client(pg_settings) as one, app_client(pg_settings) as two:
        bots = [make_bot(one), make_bot(two)]
        for k, b in enumerate(bots):
            assert b.enrol(participant=f"last-{k}").status_code == 303
            b.advance_to("comparison")
        start = threading.Barrier(2)
        codes: list[int] = []

        def finish(b: Any) -> None:
            start.wait()
            codes.append(b.answer("comparison", {"looks_better": 2, "more_natural": 2}).status_code)

        threads = [threading.Thread(target=finish, args=(b,)) for b in bots]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        assert codes == [201, 201]
        assert make_bot(one).start(participant="after").status_code == 403
    with factory() as session:
        study = session.get(Study, "demo")
        assert study is not None
        assert study.recruitment_open is False
        closings = session.query(AuditEntry).filter_by(action="target_reached").count()
        assert closings == 1
    engine.dispose()
