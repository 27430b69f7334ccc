"""The dashboard's participant tools for a Prolific study: find a participant by recruiter id,
see the playback flags, exclude with confirmation and undo it, and reset a session (all in the
audit log)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
from experimenter_support import Session, add_user
from fastapi.testclient import TestClient
from sqlalchemy import select

from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.models import AuditEntry, Participant, Response, Study
from app.study.study_file import parse_study

Bot = Any


@pytest.fixture
def exp(seeded: Settings, app_client: Callable[[Settings], TestClient]) -> Iterator[Session]:
    add_user(seeded)
    with app_client(seeded) as http:
        s = Session(http)
        s.login()
        yield s


def _one(settings: Settings, **where: str) -> Participant:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as db:
            stmt = select(Participant)
            for name, value in where.items():
                stmt = stmt.where(getattr(Participant, name) == value)
            p = db.scalars(stmt).one()
            db.expunge(p)
            return p
    finally:
        engine.dispose()


def _actions(settings: Settings) -> list[str]:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as db:
            return [a.action for a in db.scalars(select(AuditEntry).order_by(AuditEntry.id))]
    finally:
        engine.dispose()


def test_find_a_participant_by_recruiter_id_and_see_the_flags(
    exp: Session, bot: Callable[[], Bot], seeded: Settings
) -> None:
    a = bot()
    a.start(PROLIFIC_PID="5f1e2d3c4b5a", STUDY_ID="study-x", SESSION_ID="sess-77")
    a.advance_to("example_walk")
    a.post_json(  # Play pressed, then the tab closed: a partial play
        "/api/playback/start", {"clip_id": a.clip_id("example_walk")}, key="start-0001"
    )
    b = bot()
    b.start(participant="lab-label-9")
    b.advance_to("screening")
    page = exp.get("/dashboard/studies/demo/participants?q=5F1E2D").text  # case-insensitive
    pid = _one(seeded, prolific_pid="5f1e2d3c4b5a").id
    assert pid in page
    assert _one(seeded, participant_label="lab-label-9").id not in page
    assert "sess-77" in page
    assert "partial play" in page
    by_session = exp.get("/dashboard/studies/demo/participants?q=sess-77").text
    assert pid in by_session
    nobody = exp.get("/dashboard/studies/demo/participants?q=no-such-id").text
    assert "No participant matches" in nobody
    detail = exp.get(f"/dashboard/studies/demo/participants/{pid}").text
    assert 'id="prolific-pid">5f1e2d3c4b5a<' in detail
    assert "1 partial play(s)" in detail
    flagged = exp.get("/api/experimenter/studies/demo/enrolment").json()["playback"]
    assert flagged["participants_flagged"] == [pid]


def test_search_by_recruiter_id_works_when_only_the_hash_is_kept(
    exp: Session, bot: Callable[[], Bot], seeded: Settings
) -> None:
    engine = make_engine(seeded)
    with make_sessionmaker(engine)() as db:
        study = db.get(Study, "demo")
        assert study is not None
        study.config = {
            **study.config,
            "recruitment": {**study.config["recruitment"], "store_recruiter_ids": False},
        }
        study.config_sha256 = parse_study(study.config, source="test").sha256()  # new digest
        db.commit()
    engine.dispose()
    b = bot()
    b.start(PROLIFIC_PID="hidden-pid-1")
    b.advance_to("screening")
    p = _one(seeded, recruiter_source="prolific")
    assert p.prolific_pid is None
    assert p.id in exp.get("/dashboard/studies/demo/participants?q=hidden-pid-1").text
    assert p.id not in exp.get("/dashboard/studies/demo/participants?q=hidden-pid").text


def test_exclusion_needs_confirmation_and_can_be_undone(
    exp: Session, bot: Callable[[], Bot], seeded: Settings
) -> None:
    b = bot()
    b.start(participant="undo-me")
    b.advance_to("questionnaire_1")
    pid = _one(seeded, participant_label="undo-me").id
    url = f"/dashboard/studies/demo/participants/{pid}"
    assert exp.post(f"{url}/exclude", {"reason": "too fast"}).status_code == 422
    assert _one(seeded, id=pid).status == "in_progress"
    assert exp.post(f"{url}/exclude", {"reason": "too fast", "confirm": "yes"}).status_code == 303
    assert b.current_step() == "excluded"
    assert 'id="undo-exclusion"' in exp.get(url).text
    assert exp.post(f"{url}/undo-exclusion", {}).status_code == 303
    p = _one(seeded, id=pid)
    assert (p.status, p.step, p.exclusion_reason) == ("in_progress", "questionnaire_1", None)
    assert b.current_step() == "questionnaire_1"  # the participant goes on where they were
    assert exp.post(f"{url}/undo-exclusion", {}).status_code == 409  # nothing left to undo
    changes = [a for a in _actions(seeded) if a in ("exclude", "undo_exclude")]
    assert changes == ["exclude", "undo_exclude"]  # page views are logged too: left out
    # a screened-out participant is not the experimenter's exclusion: no undo
    s = bot()
    s.start(participant="screened")
    s.advance_to("screening")
    s.post_form("screening", {"adult": "no", "colour_vision": "yes", "animation_experience": "no"})
    sid = _one(seeded, participant_label="screened").id
    assert (
        exp.post(f"/dashboard/studies/demo/participants/{sid}/undo-exclusion", {}).status_code
        == 409
    )


def test_reset_starts_the_session_again_from_the_link(
    exp: Session, bot: Callable[[], Bot], seeded: Settings, counts: Callable[[], dict[str, int]]
) -> None:
    b = bot()
    b.start(PROLIFIC_PID="stuck-pid")
    b.advance_to("questionnaire_2")
    before = _one(seeded, prolific_pid="stuck-pid")
    url = f"/dashboard/studies/demo/participants/{before.id}"
    wrong = exp.post(f"{url}/reset", {"confirm": "wrong"})
    assert wrong.status_code == 422
    assert "type the participant id to confirm the reset" in wrong.text
    assert counts()["responses"] == 4
    unknown = "/dashboard/studies/demo/participants/p_ffffffffffffffff"
    assert exp.post(f"{unknown}/reset", {"confirm": "p_ffffffffffffffff"}).status_code == 404
    assert exp.post(f"{unknown}/undo-exclusion", {}).status_code == 404
    assert counts()["responses"] == 4
    done = exp.post(f"{url}/reset", {"confirm": before.id})
    assert done.status_code == 303
    assert counts()["responses"] == 0
    assert counts()["playbacks"] == 0
    after = _one(seeded, id=before.id)
    assert (after.step, after.status, after.group) == ("consent", "in_progress", before.group)
    assert b.get("/s/demo/consent").status_code == 403  # every old token stops working
    again = bot()  # the participant opens the link again (any browser)
    assert again.start(PROLIFIC_PID="stuck-pid").headers["location"] == "/s/demo/consent"
    again.advance_to("done")
    engine = make_engine(seeded)
    with make_sessionmaker(engine)() as db:
        assert len(db.scalars(select(Response)).all()) == 10
        entry = db.scalars(select(AuditEntry).where(AuditEntry.action == "reset")).one()
        assert entry.detail["deleted"]["responses"] == 4
    engine.dispose()
