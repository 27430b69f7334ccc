"""POST /api/responses: stored once, acknowledged after commit, bad input changes nothing."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

RATINGS = {"quality": 3, "natural": 2, "realistic": 4, "noticeable": 1}


@pytest.fixture
def at_questionnaire(bot: Callable[[], Any]) -> Any:
    b = bot()
    b.start(participant="q-bot")
    b.advance_to("questionnaire_1")
    return b


def _problem(resp: Any, status: int, slug: str) -> dict[str, Any]:
    assert resp.status_code == status, resp.text
    assert resp.headers["content-type"].startswith("application/problem+json")
    body: dict[str, Any] = resp.json()
    assert body["type"] == f"/problems/{slug}"
    assert body["status"] == status
    assert body["instance"] == resp.request.url.path
    return body


def test_answers_are_stored_and_acknowledged(at_questionnaire: Any, counts: Any) -> None:
    resp = at_questionnaire.answer("questionnaire_1", RATINGS, key="key-0001")
    assert resp.status_code == 201
    body = resp.json()
    assert body["next_step"] == "clip_2"
    assert body["next_url"] == "/s/demo/clip_2"
    assert [a["item_id"] for a in body["answers"]] == list(RATINGS)
    assert counts()["responses"] == 4


def test_same_key_returns_original_result_and_no_second_row(
    at_questionnaire: Any, counts: Any
) -> None:
    keyed_before = counts()["idempotency_records"]
    first = at_questionnaire.answer("questionnaire_1", RATINGS, key="key-0002")
    again = at_questionnaire.answer("questionnaire_1", RATINGS, key="key-0002")
    assert again.status_code == first.status_code == 201
    assert again.json() == first.json()
    assert counts()["responses"] == 4
    assert counts()["idempotency_records"] == keyed_before + 1


def test_same_key_with_other_answers_is_refused(at_questionnaire: Any, counts: Any) -> None:
    at_questionnaire.answer("questionnaire_1", RATINGS, key="key-0003")
    before = counts()
    resp = at_questionnaire.answer("questionnaire_1", {**RATINGS, "quality": 0}, key="key-0003")
    _problem(resp, 409, "idempotency-key-reused")
    assert counts() == before


def test_new_key_after_answering_is_a_conflict(at_questionnaire: Any, counts: Any) -> None:
    at_questionnaire.answer("questionnaire_1", RATINGS, key="key-0004")
    before = counts()
    resp = at_questionnaire.answer("questionnaire_1", RATINGS, key="key-0005")
    _problem(resp, 409, "wrong-step")
    assert counts() == before


@pytest.mark.parametrize(
    ("answers", "field"),
    [
        ([{"item_id": "quality", "rating_raw": 7}], "answers.0.rating_raw"),
        ([{"item_id": "quality", "rating_raw": "three"}], "answers.0.rating_raw"),
        ([{"item_id": "quality", "rating_raw": "3"}], "answers.0.rating_raw"),
        ([{"item_id": "quality", "rating_raw": 3.5}], "answers.0.rating_raw"),
        ([{"item_id": "quality", "rating_raw": -1}], "answers.0.rating_raw"),
        ([{"item_id": "quality", "rating_raw": 1, "rt_ms": -5}], "answers.0.rt_ms"),
    ],
)
def test_bad_values_are_422_and_change_nothing(
    at_questionnaire: Any, counts: Any, answers: list[dict[str, Any]], field: str
) -> None:
    before = counts()
    resp = at_questionnaire.post_json(
        "/api/responses", {"step": "questionnaire_1", "answers": answers}, key="key-bad-001"
    )
    body = _problem(resp, 422, "invalid-response")
    assert field in [e["field"] for e in body["errors"]]
    assert counts() == before


def test_missing_and_unknown_items_change_nothing(at_questionnaire: Any, counts: Any) -> None:
    before = counts()
    partial = {"quality": 1, "natural": 1, "bogus": 2}
    body = _problem(
        at_questionnaire.answer("questionnaire_1", partial, key="key-0006"), 422, "invalid-response"
    )
    messages = " ".join(e["message"] for e in body["errors"])
    assert "missing" in messages
    assert "not an item" in messages
    assert counts() == before


def test_unknown_step_is_404(at_questionnaire: Any, counts: Any) -> None:
    before = counts()
    _problem(
        at_questionnaire.answer("questionnaire_9", RATINGS, key="key-0007"), 404, "unknown-step"
    )
    assert counts() == before


def test_key_is_required_and_checked(at_questionnaire: Any, counts: Any) -> None:
    before = counts()
    body = {"step": "questionnaire_1", "answers": [{"item_id": "quality", "rating_raw": 1}]}
    _problem(at_questionnaire.post_json("/api/responses", body), 422, "invalid-response")
    _problem(
        at_questionnaire.post_json("/api/responses", body, key="bad key!"), 422, "invalid-response"
    )
    assert counts() == before


def test_forged_token_is_403(client: Any, at_questionnaire: Any, counts: Any) -> None:
    before = counts()
    forged = at_questionnaire.token[:-2] + (
        "AA" if not at_questionnaire.token.endswith("AA") else "BB"
    )
    body = {"step": "questionnaire_1", "answers": [{"item_id": "quality", "rating_raw": 1}]}
    resp = client.post(
        "/api/responses",
        json=body,
        headers={"x-participant-token": forged, "Idempotency-Key": "key-0008"},
    )
    _problem(resp, 403, "invalid-token")
    resp = client.post("/api/responses", json=body, headers={"Idempotency-Key": "key-0009"})
    _problem(resp, 403, "no-session")
    assert counts() == before


def test_other_participant_in_body_is_403(at_questionnaire: Any, counts: Any) -> None:
    before = counts()
    body = {
        "step": "questionnaire_1",
        "participant_id": "p_0000000000000000",
        "answers": [{"item_id": k, "rating_raw": v} for k, v in RATINGS.items()],
    }
    _problem(
        at_questionnaire.post_json("/api/responses", body, key="key-0010"), 403, "other-participant"
    )
    assert counts() == before


def test_oversized_body_is_413(at_questionnaire: Any, counts: Any) -> None:
    before = counts()
    body = {"step": "questionnaire_1", "answers": [{"item_id": "x" * 60, "rating_raw": 1}] * 2000}
    _problem(
        at_questionnaire.post_json("/api/responses", body, key="key-0011"), 413, "payload-too-large"
    )
    assert counts() == before


def test_malformed_json_is_422(at_questionnaire: Any, client: Any, counts: Any) -> None:
    before = counts()
    resp = client.post(
        "/api/responses",
        content=b"{not json",
        headers={
            **at_questionnaire.headers,
            "Content-Type": "application/json",
            "Idempotency-Key": "key-0012",
        },
    )
    _problem(resp, 422, "invalid-response")
    assert counts() == before


def test_comparison_is_coded_optimized_relative_to_original(
    bot: Callable[[], Any], seeded: Any
) -> None:
    from app.storage.db import make_engine, make_sessionmaker
    from app.storage.models import Participant, Response

    seen: dict[int, list[tuple[int, int]]] = {}
    for n in range(6):
        b = bot()
        b.start(participant=f"cmp-{n}")
        b.advance_to("done")
    engine = make_engine(seeded)
    with make_sessionmaker(engine)() as session:
        for resp, part in (
            session.query(Response, Participant)
            .join(Participant, Participant.id == Response.participant_id)
            .filter(Response.item_kind == "comparison")
        ):
            seen.setdefault(part.group, []).append((resp.rating_raw, resp.rating))
    engine.dispose()
    assert set(seen) == {1, 2}
    assert all(rating == raw for raw, rating in seen[1])
    assert all(rating == 4 - raw for raw, rating in seen[2])
