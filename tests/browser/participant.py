"""Scripted participants for the browser tests (oTree-bot style): one drives the real pages in
chromium (clicks, radio buttons, the player), and helpers read what the server stored (the
database and the ``transition-study export`` command).

Steps follow ``app.study.flow.FLOW``: consent → screening → instructions → example_walk →
example_bad → clip_1 → questionnaire_1 → clip_2 → questionnaire_2 → comparison → done.
"""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from playwright.sync_api import Page, expect
from sqlalchemy import select

from app.settings import Settings
from app.storage import models
from app.storage.db import make_engine, make_sessionmaker

ROOT = Path(__file__).resolve().parents[2]
STUDY = "demo"
FLOW_CLIP_FRAMES = 30  # 1 s clips (tests/browser/conftest.py seeds them): four watched per run
CLIP_STEPS = ("example_walk", "example_bad", "clip_1", "clip_2")
RATINGS_1 = {"quality": 3, "natural": 2, "realistic": 4, "noticeable": 1}
RATINGS_2 = {"quality": 1, "natural": 0, "realistic": 2, "noticeable": 3}
COMPARISON = {"looks_better": 3, "more_natural": 1}
SCREEN_OK = {"adult": "yes", "colour_vision": "yes", "animation_experience": "no"}
_CLIP_URL = re.compile(r"/api/clips/([^\"/?]+)")


@dataclass
class BrowserParticipant:
    """A participant clicking through the study pages of ``base_url`` in ``page``."""

    page: Page
    base_url: str
    study: str = STUDY
    clips_seen: dict[str, str] = field(default_factory=dict)
    playbacks: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def step(self) -> str:
        """The step in the address bar (``/s/demo/<step>``; the arrival page ``/s/demo/start``
        is the consent page of someone not enrolled yet)."""
        step = self.page.url.split("?", 1)[0].rstrip("/").rsplit("/", 1)[-1]
        return "consent" if step == "start" else step

    def start(self, label: str | None = None) -> None:
        query = f"?participant={label}" if label else ""
        self.page.goto(f"{self.base_url}/s/{self.study}/start{query}")

    def _submit(self, selector: str = "button[type=submit]") -> None:
        before = self.page.url
        with self.page.expect_navigation():
            self.page.locator(selector).first.click()
        if self.page.url == before and self.step != "instructions":
            raise AssertionError(f"submitting on {before} stayed on the page")

    def consent(self) -> None:
        assert self.step == "consent", self.page.url
        self.page.locator("#agree").check()
        self._submit()

    def screening(self, answers: Mapping[str, str] = SCREEN_OK) -> None:
        assert self.step == "screening", self.page.url
        for question, answer in answers.items():
            self.page.locator(f"input[name={question}][value={answer}]").check()
        self._submit()

    def instructions(self) -> None:
        while self.step == "instructions":
            self._submit()

    def watch(self, *, timeout_ms: float = 30_000) -> dict[str, Any]:
        """Play the clip of the current clip step, wait for Continue, and continue."""
        step = self.step
        assert step in CLIP_STEPS, self.page.url
        self.clips_seen[step] = self.clip_id()
        play = self.page.locator("#play-button")
        expect(play).to_be_enabled(timeout=timeout_ms)
        self.page.evaluate(
            "() => { window.__ended = []; document.getElementById('player')"
            ".addEventListener('clip-ended', e => window.__ended.push(e.detail)); }"
        )
        play.click()
        self.page.wait_for_function("() => window.__ended.length > 0", timeout=timeout_ms)
        detail: dict[str, Any] = self.page.evaluate("window.__ended[0]")
        self.playbacks[step] = detail
        expect(self.page.locator("#continue-button")).to_be_enabled(timeout=timeout_ms)
        self._submit("#continue-button")
        return detail

    def clip_id(self) -> str:
        """The id of the clip the current clip page plays."""
        match = _CLIP_URL.search(self.page.locator("#player").get_attribute("data-clip-url") or "")
        assert match, f"the page {self.page.url} names no clip"
        return match.group(1)

    def answer(self, values: Mapping[str, int]) -> None:
        step = self.step
        assert step in ("questionnaire_1", "questionnaire_2", "comparison"), self.page.url
        for item, value in values.items():
            self.page.locator(f"input[name={item}][value='{value}']").check()
        self._submit()

    def run_to(self, target: str) -> None:
        """Click through the study (default answers) until ``target`` is on screen."""
        for _ in range(30):
            step = self.step
            if step == target:
                return
            if step == "consent":
                self.consent()
            elif step == "screening":
                self.screening()
            elif step == "instructions":
                self.instructions()
            elif step in CLIP_STEPS:
                self.watch()
            elif step == "questionnaire_1":
                self.answer(RATINGS_1)
            elif step == "questionnaire_2":
                self.answer(RATINGS_2)
            elif step == "comparison":
                self.answer(COMPARISON)
            else:
                raise AssertionError(f"cannot go from {step!r} to {target!r}")
        raise AssertionError(f"did not reach {target!r}; at {self.page.url}")

    def token(self) -> str:
        """The participant's session cookie (to find the participant in the database)."""
        for cookie in self.page.context.cookies():
            if cookie["name"].startswith("ts_") or "token" in cookie["name"]:
                return str(cookie["value"])
        raise AssertionError("no session cookie")


def participant_rows(settings: Settings) -> list[dict[str, Any]]:
    """Every participant of the study with their responses and playbacks, from the database."""
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            out = []
            for p in session.scalars(
                select(models.Participant).order_by(models.Participant.started_at)
            ):
                responses = session.scalars(
                    select(models.Response)
                    .where(models.Response.participant_id == p.id)
                    .order_by(models.Response.id)
                ).all()
                playbacks = session.scalars(
                    select(models.Playback)
                    .where(models.Playback.participant_id == p.id)
                    .order_by(models.Playback.id)
                ).all()
                out.append(
                    {
                        "id": p.id,
                        "group": p.group,
                        "order": p.order,
                        "status": p.status,
                        "step": p.step,
                        "responses": [
                            (r.step, r.item_id, r.rating_raw, r.rating, r.stimulus_id)
                            for r in responses
                        ],
                        "playbacks": [
                            (b.step, b.stimulus_id, b.frames_drawn, b.frames_dropped, b.complete)
                            for b in playbacks
                        ],
                    }
                )
            return out
    finally:
        engine.dispose()


def export_csv(
    settings: Settings, out_dir: Path, study: str = STUDY
) -> dict[str, list[dict[str, str]]]:
    """Run ``transition-study export --format csv`` on the study's database; the tables."""
    env = {
        **os.environ,
        "TS_DATABASE_URL": settings.database_url,
        "TS_DATA_DIR": str(settings.data_dir),
        "TS_SECRET_KEY": settings.secret_key.get_secret_value(),
        "TS_ENVIRONMENT": "test",
    }
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "export",
            "--format",
            "csv",
            str(out_dir),
            "--study",
            study,
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    tables = {}
    for name in ("responses", "participants"):
        with (out_dir / f"{name}.csv").open(encoding="utf-8", newline="") as fh:
            tables[name] = list(csv.DictReader(fh))
    return tables
