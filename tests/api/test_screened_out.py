"""A screened-out participant gets the study file's screened-out code (or redirect); one
excluded by the experimenter does not."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from fake_clips import fake_stimulus_set

from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.study.seeding import seed_study
from app.study.study_file import Completion, StudyFileError, load_study, parse_study

Bot = Any


def _seed(settings: Settings, study_id: str, completion: dict[str, str]) -> None:
    config = load_study(settings.study_file)
    config = config.model_copy(
        update={"id": study_id, "completion": Completion.model_validate(completion)}
    )
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            seed_study(
                session,
                settings,
                config,
                source_path=settings.study_file,
                builder=fake_stimulus_set,
            )
    finally:
        engine.dispose()


def _screen_out(bot: Callable[[], Bot], study_id: str) -> str:
    b = bot()
    b.study_id = study_id
    b.start(participant="out-1")
    b.advance_to("screening")
    resp = b.post_form(
        "screening", {"adult": "no", "colour_vision": "yes", "animation_experience": "no"}
    )
    assert resp.headers["location"] == f"/s/{study_id}/excluded"
    page = b.get(f"/s/{study_id}/excluded")
    assert page.status_code == 200
    return page.text


def test_screened_out_code_is_shown(seeded: Settings, bot: Callable[[], Bot]) -> None:
    _seed(seeded, "coded", {"code": "DONE-1", "screened_out_code": "SCREENED-9"})
    text = _screen_out(bot, "coded")
    assert '<p class="code" id="screened-out-code">SCREENED-9</p>' in text
    assert "DONE-1" not in text


def test_screened_out_redirect_is_offered(seeded: Settings, bot: Callable[[], Bot]) -> None:
    url = "https://app.prolific.com/submissions/complete?cc=SCRN"
    _seed(seeded, "redir", {"code": "DONE-1", "screened_out_redirect_url": url})
    text = _screen_out(bot, "redir")
    assert f'href="{url}"' in text.replace("&amp;", "&")
    assert 'http-equiv="refresh"' in text


def test_without_a_screened_out_code_none_is_shown(
    seeded: Settings, bot: Callable[[], Bot]
) -> None:
    _seed(seeded, "plain", {"code": "DONE-1"})  # (the demo study has a screened-out code)
    text = _screen_out(bot, "plain")
    assert "screened-out-code" not in text
    assert "DONE-1" not in text


def test_both_screened_out_code_and_redirect_are_refused() -> None:
    with pytest.raises(StudyFileError, match=r"at most one of completion\.screened_out_code"):
        parse_study(
            {
                **load_study(Settings().study_file).model_dump(mode="json"),
                "completion": {
                    "code": "X",
                    "screened_out_code": "Y",
                    "screened_out_redirect_url": "https://example.org/out",
                },
            }
        )
