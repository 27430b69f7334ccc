"""Clips made by the motion pipeline (``stimuli.player_clip`` of ``stimuli.synthetic_motion``)
play in the browser player: the JS reader accepts the Python writer's documents, the fixed camera
keeps the figure in view from the first frame to the last, and the pictures are saved."""

from __future__ import annotations

import io
from datetime import UTC, datetime
from pathlib import Path

import pytest
from PIL import Image
from player_site import PlayerSite
from playwright.sync_api import Page

stimuli = pytest.importorskip("stimuli")
pytestmark = pytest.mark.browser


def canvas_png(page: Page) -> Image.Image:
    return Image.open(io.BytesIO(page.locator("#player").screenshot())).convert("RGB")


def figure_box(image: Image.Image) -> tuple[int, int, int, int] | None:
    """Bounding box of the side-tinted (saturated) limb pixels; the scene is near-grey."""
    px = image.load()
    w, h = image.size
    xs: list[int] = []
    ys: list[int] = []
    for y in range(0, h, 2):
        for x in range(0, w, 2):
            r, g, b = px[x, y]
            if max(r, g, b) - min(r, g, b) > 45:
                xs.append(x)
                ys.append(y)
    if len(xs) < 0.002 * (w // 2) * (h // 2):
        return None
    return min(xs), min(ys), max(xs), max(ys)


@pytest.mark.parametrize("kind", ["walk", "dance"])
def test_synthetic_motion_plays_and_stays_in_view(
    site: PlayerSite, artifacts: Path, kind: str
) -> None:
    motion = stimuli.synthetic_motion(kind, seed=0, duration_s=6.0, fps=30.0)
    clip = stimuli.player_clip(motion, clip_id=f"synthetic-{kind}")
    stimuli.validate_player_clip(clip)
    n = clip["n_frames"]
    site.clips[kind] = clip
    page = site.page
    page.clock.install(time=datetime(2026, 1, 1, tzinfo=UTC))
    site.open(width=640, height=480)
    site.load(kind)
    page.clock.pause_at(datetime(2026, 1, 1, 0, 0, 10, tzinfo=UTC))
    shots = {}
    shots["start"] = canvas_png(page)
    page.evaluate("player.play()")
    page.clock.run_for(3000)
    shots["middle"] = canvas_png(page)
    page.clock.run_for(3100)
    ended = site.ended()
    assert len(ended) == 1
    assert ended[0]["clip_id"] == f"synthetic-{kind}"
    assert (ended[0]["frames_drawn"], ended[0]["frames_dropped"]) == (n, 0)
    shots["end"] = canvas_png(page)
    for name, image in shots.items():
        image.save(artifacts / f"synthetic-{kind}-{name}.png")
        box = figure_box(image)
        assert box is not None, f"{kind} {name}: no figure drawn"
        w, h = image.size
        x0, y0, x1, y1 = box
        inside = x0 > 2 and y0 > 2 and x1 < w - 3 and y1 < h - 3
        assert inside, f"{kind} {name}: figure box {box} touches the {w}x{h} border"
