"""The experimenter in chromium against a live server: log in, watch the enrolment table and
balance update (polling) while scripted participants complete, preview a clip in the player,
upload BVH files, propose candidates and label ten with the keyboard, download the zip and
check it against the database."""

from __future__ import annotations

import csv
import io
import re
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import Browser, Page, expect
from sqlalchemy import func, select

from app.experimenter.auth import create_experimenter
from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.models import Participant, Response, TransitionLabel
from stimuli import save_bvh, synthetic_motion

pytestmark = pytest.mark.browser
PASSWORD = "browser test password"
six_frame_clips = pytest.mark.parametrize("study", [6], indirect=True, ids=["6-frame-clips"])


def _add_user(settings: Settings) -> None:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            create_experimenter(session, "alice", PASSWORD)
    finally:
        engine.dispose()


def _login(page: Page, base: str) -> None:
    page.goto(base + "/dashboard/studies/demo")
    expect(page).to_have_url(re.compile(r"/dashboard/login\?next="))
    page.fill("input[name=username]", "alice")
    page.fill("input[name=password]", PASSWORD)
    page.click("#login-form button[type=submit]")
    expect(page).to_have_url(base + "/dashboard/studies/demo")


def _completed(page: Page) -> int:
    cells = page.locator('#group-table [data-k="completed"]').all_inner_texts()
    return sum(int(c) for c in cells)


# The dashboard's CSP (script-src 'self') forbids eval, so these waits use locators, not
# page.wait_for_function with a string (which Playwright evaluates and CSP may refuse).
def _wait_for_completed(page: Page, n: int, *, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    cells = page.locator('#group-table [data-k="completed"]')
    while sum(int(t or 0) for t in cells.all_inner_texts()) != n:
        if time.monotonic() > deadline:
            raise AssertionError(f"the enrolment table never showed {n} completed")
        page.wait_for_timeout(200)


def _wait_for_player(page: Page) -> None:
    expect(page.locator("#player")).to_have_attribute("data-loaded", re.compile(r".*"))


@six_frame_clips
def test_experimenter_journey(
    browser: Browser,
    study: Settings,
    live_server: Callable[[Settings], Any],
    make_bot: Callable[[httpx.Client], Any],
    tmp_path: Path,
) -> None:
    _add_user(study)
    server = live_server(study)
    context = browser.new_context(viewport={"width": 1200, "height": 900}, accept_downloads=True)
    page = context.new_page()
    _login(page, server.url)
    assert _completed(page) == 0

    # scripted participants complete while the page is open; the table follows
    with httpx.Client(base_url=server.url, timeout=30, follow_redirects=False) as http:
        for k in range(3):
            bot = make_bot(http)
            bot.start(participant=f"live-{k}")
            bot.advance_to("done")
            _wait_for_completed(page, k + 1, timeout_s=15.0)
    balance = page.locator('#group-table [data-k="balance"]').all_inner_texts()
    assert sorted(int(b) for b in balance) == [1, 2]
    expect(page.locator("#imbalance")).to_have_text("1")
    assert page.locator("#completions-chart").get_attribute("data-points") == "3"

    # preview a clip in the player
    page.goto(server.url + "/dashboard/studies/demo/stimuli")
    page.locator(".preview-button").first.click()
    _wait_for_player(page)

    # motion library, candidates, ten labels by keyboard
    for name, kind in (("walk_b", "walk"), ("dance_b", "dance")):
        save_bvh(synthetic_motion(kind, seed=3, duration_s=8.0), tmp_path / f"{name}.bvh")
    page.goto(server.url + "/dashboard/library")
    page.set_input_files("input[name=bvh]", [tmp_path / "walk_b.bvh", tmp_path / "dance_b.bvh"])
    page.click("#upload-form button[type=submit]")
    expect(page.locator("#library")).to_contain_text("dance_b")
    page.goto(server.url + "/dashboard/labelling")
    page.click("button:has-text('Propose candidates')")
    expect(page.locator("#job-status")).to_have_text("done", timeout=60_000)
    page.goto(server.url + "/dashboard/labelling/next")
    for k in range(10):
        expect(page).to_have_url(re.compile(r"/candidates/\d+$"))
        url = page.url
        _wait_for_player(page)
        page.keyboard.press("b" if k % 3 == 0 else "g")
        page.wait_for_url(lambda u, url=url: u != url)
    engine = make_engine(study)
    with make_sessionmaker(engine)() as session:
        labels = list(session.scalars(select(TransitionLabel)))
        assert len(labels) == 10
        assert sum(lab.label == "bad" for lab in labels) == 4
        assert {lab.rater for lab in labels} == {"alice"}
        n_responses = int(session.scalar(select(func.count()).select_from(Response)) or 0)
        ids = set(session.scalars(select(Participant.id)))
    engine.dispose()

    # the zip
    page.goto(server.url + "/dashboard/studies/demo")
    with page.expect_download() as info:
        page.click("#download-zip")
    blob = Path(info.value.path()).read_bytes()
    with zipfile.ZipFile(io.BytesIO(blob)) as zf:
        files = {Path(n).name: zf.read(n).decode("utf-8") for n in zf.namelist()}
    assert {"README.md", "responses.csv", "participants.json", "codebook.md"} <= set(files)
    rows = list(csv.DictReader(io.StringIO(files["responses.csv"])))
    assert len(rows) == n_responses
    assert {r["participant_id"] for r in rows} == ids
    context.close()
