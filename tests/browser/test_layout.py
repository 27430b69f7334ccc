"""The participant pages at the viewports people use (desktop 1280x800, laptop 1366x657, phone
390x844 portrait and 844x390 landscape): Play visible without scrolling, the whole canvas on
screen while it plays, one Likert layout everywhere, and tap targets of at least 44 CSS px."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from participant import BrowserParticipant
from playwright.sync_api import Browser, Page, expect

from app.settings import Settings

pytestmark = pytest.mark.browser
Server = Any
StartServer = Callable[[Settings], Server]
MIN_TARGET_PX = 44

VIEWPORTS = {
    "desktop-1280x800": {"viewport": {"width": 1280, "height": 800}},
    "laptop-1366x657": {"viewport": {"width": 1366, "height": 657}},
    "phone-portrait-390x844": {
        "viewport": {"width": 390, "height": 844},
        "is_mobile": True,
        "has_touch": True,
        "device_scale_factor": 3,
    },
    "phone-landscape-844x390": {
        "viewport": {"width": 844, "height": 390},
        "is_mobile": True,
        "has_touch": True,
        "device_scale_factor": 3,
    },
}

# Click Play, then read where the canvas and the Play button are, at once and when the clip ends.
PLAY_AND_MEASURE = """() => new Promise((resolve) => {
  const canvas = document.getElementById("player");
  const play = document.getElementById("play-button");
  const box = (el) => { const r = el.getBoundingClientRect();
    return {top: r.top, bottom: r.bottom, left: r.left, right: r.right, height: r.height}; };
  const before = {play: box(play), scrollY: window.scrollY};
  const during = [];
  canvas.addEventListener("clip-ended", () => resolve({before, during,
      atEnd: box(canvas), width: window.innerWidth, height: window.innerHeight}), {once: true});
  play.click();
  during.push({canvas: box(canvas), play: box(play), state: canvas.dataset.state});
})"""


def _inside(b: dict[str, float], width: float, height: float) -> bool:
    return b["top"] >= 0 and b["left"] >= 0 and b["bottom"] <= height and b["right"] <= width


def _targets_too_small(page: Page, selector: str) -> list[str]:
    sizes: list[dict[str, Any]] = page.eval_on_selector_all(
        selector,
        "els => els.map(e => { const r = e.getBoundingClientRect();"
        " return {text: e.textContent.trim().slice(0, 30), w: r.width, h: r.height}; })",
    )
    assert sizes, f"no element matches {selector}"
    return [
        f"{s['text']!r} {s['w']:.0f}x{s['h']:.0f}"
        for s in sizes
        if s["w"] < MIN_TARGET_PX or s["h"] < MIN_TARGET_PX
    ]


@pytest.mark.parametrize("study", [10], indirect=True, ids=["10-frame-clips"])
@pytest.mark.parametrize("device", list(VIEWPORTS), ids=list(VIEWPORTS))
def test_pages_fit_the_viewport_and_have_large_targets(
    browser: Browser, study: Settings, live_server: StartServer, device: str
) -> None:
    server = live_server(study)
    context = browser.new_context(**VIEWPORTS[device])
    try:
        bot = BrowserParticipant(context.new_page(), server.url)
        page = bot.page
        bot.start(f"layout-{device}")
        assert _targets_too_small(page, "form.study-form button, .check label") == []
        bot.consent()
        assert _targets_too_small(page, "fieldset.choice label, form.study-form button") == []
        bot.screening()
        bot.instructions()
        assert bot.step == "example_walk"
        expect(page.locator("#play-button")).to_be_enabled()
        m = page.evaluate(PLAY_AND_MEASURE)
        w, h = m["width"], m["height"]
        assert m["before"]["scrollY"] == 0
        assert _inside(m["before"]["play"], w, h), f"Play below the fold: {m['before']}"
        now = m["during"][0]
        assert _inside(now["canvas"], w, h), f"canvas not fully visible on Play: {now}"
        assert _inside(now["play"], w, h), f"Play scrolled away: {now}"
        assert _inside(m["atEnd"], w, h), f"canvas not fully visible at the end: {m['atEnd']}"
        # the canvas is not shrunk to nothing to fit: at least 40 % of the short side
        assert now["canvas"]["height"] >= 0.4 * min(w, h) or now["canvas"]["height"] >= 250
        expect(page.locator("#continue-button")).to_be_enabled()
        bot._submit("#continue-button")
        bot.run_to("questionnaire_1")
        points = page.eval_on_selector_all(
            "#item-quality .point",
            "els => els.map(e => { const r = e.getBoundingClientRect();"
            " return [r.left, r.top, r.width, r.height]; })",
        )
        assert len(points) == 5
        lefts = {round(p[0]) for p in points}
        tops = [p[1] for p in points]
        assert len(lefts) == 1, f"the options are not in one column at {device}: {points}"
        assert tops == sorted(tops), points
        assert len(set(tops)) == 5, points
        assert _targets_too_small(page, ".point, form.study-form button") == []
    finally:
        context.close()
