"""The skeleton player (app/static/js/player.js) on a static page: timing by the clock, the
``clip-ended`` contract, loading and preloading, errors, keyboard, pixel ratio, and pixels."""

from __future__ import annotations

import io
import math
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
from PIL import Image
from player_clips import walking_clip
from player_site import ORIGIN, PlayerSite
from playwright.sync_api import Page, expect

pytestmark = pytest.mark.browser

N_FRAMES = 180
FPS = 30.0
DETAIL_KEYS = {
    "clip_id",
    "frames_drawn",
    "frames_dropped",
    "started_at",
    "ended_at",
    "duration_ms",
    "fps",
    "refresh_estimate_hz",
}


@pytest.fixture
def walk_site(site: PlayerSite) -> PlayerSite:
    site.clips["walk"] = walking_clip("test-walk", N_FRAMES, FPS)
    site.clips["short"] = walking_clip("test-short", 12, FPS)
    return site


def wait_ended(page: Page, count: int = 1, timeout_ms: float = 30_000) -> list[dict[str, Any]]:
    page.wait_for_function(
        f"() => window.__ended.length >= {count}", timeout=timeout_ms, polling=50
    )
    ended: list[dict[str, Any]] = page.evaluate("window.__ended")
    return ended


def oracle(ticks: list[float], n_frames: int, fps: float) -> tuple[int, int, float]:
    """Frames drawn, frames dropped and play time (ms) for display ticks at ``ticks`` (ms).

    The rule from the issue: the clip frame shown at time t after the first paint is
    floor(t * fps); every clip frame never shown is dropped; the clip ends at t >= n / fps.
    """
    t0 = ticks[0]
    last, drawn, dropped = -1, 0, 0
    for now in ticks:
        frame = math.floor((now - t0) * fps / 1000 + 1e-6)
        if frame >= n_frames:
            return drawn, dropped + n_frames - 1 - last, now - t0
        if frame != last:
            dropped += max(0, frame - last - 1)
            drawn += 1
            last = frame
    raise AssertionError(f"the clip did not end within {len(ticks)} ticks")


def canvas_png(page: Page) -> Image.Image:
    return Image.open(io.BytesIO(page.locator("#player").screenshot())).convert("RGB")


def figure_pixels(image: Image.Image) -> tuple[int, int, tuple[int, int, int, int] | None]:
    """Bluish (left limbs) and orange (right limbs) pixel counts, and their bounding box.

    The sky, floor and shadow are near-grey; only the figure's side-tinted limbs are saturated.
    """
    px = image.load()
    w, h = image.size
    blue = orange = 0
    x0, y0, x1, y1 = w, h, -1, -1
    for y in range(0, h, 2):
        for x in range(0, w, 2):
            r, g, b = px[x, y]
            if b - r > 35 and b > g:
                blue += 1
            elif r - b > 35 and r > g:
                orange += 1
            else:
                continue
            x0, y0, x1, y1 = min(x0, x), min(y0, y), max(x1, x), max(y1, y)
    return blue, orange, ((x0, y0, x1, y1) if x1 >= 0 else None)


def assert_figure_in_frame(image: Image.Image, name: str) -> None:
    blue, orange, box = figure_pixels(image)
    w, h = image.size
    sampled = (w // 2) * (h // 2)
    assert blue > 0.002 * sampled, f"{name}: only {blue} left-limb pixels of {sampled} sampled"
    assert orange > 0.002 * sampled, f"{name}: only {orange} right-limb pixels of {sampled}"
    assert box is not None
    x0, y0, x1, y1 = box
    inside = x0 > 2 and y0 > 2 and x1 < w - 3 and y1 < h - 3
    assert inside, f"{name}: the figure's box {box} touches the {w}x{h} border"
    colours = len(image.getcolors(maxcolors=1 << 24) or [])
    assert colours > 300, f"{name}: only {colours} distinct colours: blank or flat drawing"


def test_plays_once_in_real_time(walk_site: PlayerSite) -> None:
    page = walk_site.open()
    walk_site.load("walk")
    assert page.evaluate("player.state") == "ready"
    assert page.evaluate("player.play()") is True
    ended = wait_ended(page)
    assert len(ended) == 1
    d = ended[0]
    assert set(d) >= DETAIL_KEYS
    assert d["clip_id"] == "test-walk"
    assert d["fps"] == FPS
    assert d["frames_drawn"] + d["frames_dropped"] == N_FRAMES
    # headless chromium on 2 shared cores: loose bounds; timing is by the clock, not the paints
    assert d["frames_drawn"] >= 0.5 * N_FRAMES, d
    assert 5900 <= d["duration_ms"] <= 7500, d
    wall_ms = (
        datetime.fromisoformat(d["ended_at"]) - datetime.fromisoformat(d["started_at"])
    ).total_seconds() * 1000
    assert abs(wall_ms - d["duration_ms"]) < 1000, (wall_ms, d)
    assert d["refresh_estimate_hz"] is not None
    assert d["refresh_estimate_hz"] > 10, d
    assert page.evaluate("player.state") == "finished"
    assert page.locator("#status").inner_text() == "Finished."
    page.wait_for_timeout(300)
    assert len(walk_site.ended()) == 1, "clip-ended must fire once per play-through"
    assert page.evaluate("player.play()") is False, "replays are not allowed on this page"


@pytest.mark.parametrize("hz", [144.0, 60.0, 20.0])
def test_clip_time_follows_the_clock_not_the_refresh_rate(
    walk_site: PlayerSite, fake_vsync: Callable[..., None], hz: float
) -> None:
    fake_vsync(hz)
    page = walk_site.open()
    walk_site.load("walk")
    page.evaluate("player.play()")
    d = wait_ended(page)[0]
    ticks: list[float] = page.evaluate("window.__vsync.log")
    drawn, dropped, play_ms = oracle(ticks, N_FRAMES, FPS)
    assert (d["frames_drawn"], d["frames_dropped"]) == (drawn, dropped)
    assert d["duration_ms"] == pytest.approx(play_ms, abs=0.06)
    period = 1000 / hz
    # the same 6 s whatever the screen: ends on the first refresh at or after 6000 ms
    assert 6000 - 1e-6 <= d["duration_ms"] < 6000 + period + 1e-6
    if hz >= FPS:
        assert (d["frames_drawn"], d["frames_dropped"]) == (N_FRAMES, 0)
    else:  # a 20 Hz screen can show only two of every three 30 fps frames
        assert d["frames_drawn"] == pytest.approx(N_FRAMES * hz / FPS, abs=1)
    assert d["refresh_estimate_hz"] == pytest.approx(hz, rel=0.01)


def test_a_late_paint_drops_frames_and_keeps_time(
    walk_site: PlayerSite, fake_vsync: Callable[..., None]
) -> None:
    fake_vsync(60.0, stalls={120: 200.0})
    page = walk_site.open()
    walk_site.load("walk")
    page.evaluate("player.play()")
    d = wait_ended(page)[0]
    ticks: list[float] = page.evaluate("window.__vsync.log")
    drawn, dropped, _ = oracle(ticks, N_FRAMES, FPS)
    assert (d["frames_drawn"], d["frames_dropped"]) == (drawn, dropped)
    assert 5 <= dropped <= 7  # 216.7 ms gap at 30 fps: 6.5 frame periods
    assert d["frames_drawn"] + d["frames_dropped"] == N_FRAMES
    assert d["longest_gap_ms"] == pytest.approx(1000 / 60 + 200, abs=0.1)
    assert 6000 <= d["duration_ms"] < 6000 + 1000 / 60 + 1e-6


def test_pause_stops_the_clip_clock(walk_site: PlayerSite, fake_vsync: Callable[..., None]) -> None:
    fake_vsync(60.0)
    page = walk_site.open()
    walk_site.load("walk")
    page.evaluate("window.__vsync.stopAtTick = 60; player.play()")
    page.wait_for_function("() => window.__vsync.paused", polling=10)
    page.evaluate("player.pause(); window.__vsync.advance(2000); window.__vsync.resume()")
    assert page.evaluate("player.stats().frames_drawn") == 30
    assert page.evaluate("player.state") == "paused"
    assert page.locator("#status").inner_text() == "Paused."
    page.wait_for_timeout(100)
    assert walk_site.ended() == []
    page.evaluate("player.play()")
    d = wait_ended(page)[0]
    assert (d["frames_drawn"], d["frames_dropped"]) == (N_FRAMES, 0)
    assert 2000 <= d["paused_ms"] <= 2000 + 1000 / 60 + 1  # at most one more refresh passed
    assert 6000 <= d["duration_ms"] < 6000 + 1000 / 60 + 1e-6


def test_hidden_tab_pauses_and_counts_an_interruption(
    walk_site: PlayerSite, fake_vsync: Callable[..., None]
) -> None:
    fake_vsync(60.0)
    page = walk_site.open()
    walk_site.load("walk")
    page.evaluate("window.__vsync.stopAtTick = 30; player.play()")
    page.wait_for_function("() => window.__vsync.paused", polling=10)
    set_visibility = """state => {
        Object.defineProperty(document, "visibilityState", {configurable: true, get: () => state});
        document.dispatchEvent(new Event("visibilitychange"));
    }"""
    page.evaluate(set_visibility, "hidden")
    assert page.evaluate("player.state") == "paused"
    page.evaluate("window.__vsync.advance(5000)")
    page.evaluate(set_visibility, "visible")
    page.evaluate("window.__vsync.resume()")
    d = wait_ended(page)[0]
    assert d["interruptions"] == 1
    assert 5000 <= d["paused_ms"] <= 5000 + 1000 / 60 + 1
    assert (d["frames_drawn"], d["frames_dropped"]) == (N_FRAMES, 0)


def test_fast_forward_with_playwright_clock_and_screenshots(
    walk_site: PlayerSite, artifacts: Path
) -> None:
    page = walk_site.page
    page.clock.install(time=datetime(2026, 1, 1, tzinfo=UTC))
    walk_site.open()
    walk_site.load("walk")
    page.clock.pause_at(datetime(2026, 1, 1, 0, 0, 10, tzinfo=UTC))  # only run_for moves time
    first = canvas_png(page)
    first.save(artifacts / "player-frame-000.png")
    assert_figure_in_frame(first, "poster (frame 0)")
    page.evaluate("player.play()")
    page.clock.run_for(3000)
    assert page.evaluate("player.state") == "playing"
    middle = canvas_png(page)
    middle.save(artifacts / "player-mid-clip.png")
    assert_figure_in_frame(middle, "mid-clip")
    assert page.evaluate("player.stats().frames_drawn") == pytest.approx(91, abs=1)
    page.clock.run_for(3500)
    ended = walk_site.ended()
    assert len(ended) == 1
    d = ended[0]
    assert (d["frames_drawn"], d["frames_dropped"]) == (N_FRAMES, 0)
    assert 6000 <= d["duration_ms"] <= 6016 + 1e-6  # Playwright's fake frames are 16 ms apart
    last = canvas_png(page)
    last.save(artifacts / "player-frame-179.png")
    assert_figure_in_frame(last, "final pose")
    # the window follows the figure: it fills most of the canvas height in every frame and
    # stays near the middle, while the floor slides by under it
    for name, image in (("poster", first), ("mid-clip", middle), ("final pose", last)):
        box = figure_pixels(image)[2]
        assert box is not None
        assert box[3] - box[1] >= 0.35 * image.size[1], (name, box, image.size)
        assert abs((box[0] + box[2]) / 2 - image.size[0] / 2) < 0.2 * image.size[0], (name, box)
    assert first.crop((0, first.size[1] - 40, first.size[0], first.size[1])).tobytes() != (
        last.crop((0, last.size[1] - 40, last.size[0], last.size[1])).tobytes()
    ), "the floor did not move under the figure"
    page.screenshot(path=str(artifacts / "player-page.png"))


def test_clip_framing_shows_the_whole_walk_in_one_fixed_window(
    walk_site: PlayerSite, artifacts: Path
) -> None:
    page = walk_site.page
    page.clock.install(time=datetime(2026, 1, 1, tzinfo=UTC))
    walk_site.open()
    page.evaluate("document.getElementById('player').dataset.framing = 'clip'")
    walk_site.load("walk")
    page.clock.pause_at(datetime(2026, 1, 1, 0, 0, 10, tzinfo=UTC))
    first = canvas_png(page)
    page.evaluate("player.play()")
    page.clock.run_for(6500)
    assert len(walk_site.ended()) == 1
    last = canvas_png(page)
    last.save(artifacts / "player-clip-framing-end.png")
    assert_figure_in_frame(first, "poster, clip framing")
    assert_figure_in_frame(last, "final pose, clip framing")
    b0, b1 = figure_pixels(first)[2], figure_pixels(last)[2]
    assert b0 is not None
    assert b1 is not None
    # the figure walks across the fixed window, and is much smaller than with figure framing
    assert abs((b0[0] + b0[2]) / 2 - (b1[0] + b1[2]) / 2) > 0.25 * first.size[0], (b0, b1)
    assert b0[3] - b0[1] < 0.25 * first.size[1], b0


def test_nothing_is_painted_before_the_clip_is_loaded_and_preload_caches(
    walk_site: PlayerSite,
) -> None:
    page = walk_site.open()
    walk_site.hold_clips = True
    page.evaluate(
        """() => {
        window.pending = TSPlayer.fromUrl(document.getElementById('player'), '/clips/walk');
        window.preloaded = TSPlayer.preload(['/clips/walk', '/clips/short']);
    }"""
    )
    expect(page.locator("#player")).to_have_attribute("data-state", "loading")
    assert "Loading" in page.locator("#status").inner_text()
    painted = page.evaluate(
        """() => {
        const c = document.getElementById('player');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0;
        for (let i = 3; i < d.length; i += 4) n += d[i] ? 1 : 0;
        return n;
    }"""
    )
    assert painted == 0
    walk_site.release()
    state = page.evaluate(
        "async () => { window.player = await window.pending; return player.state; }"
    )
    assert state == "ready"
    clips = page.evaluate("async () => (await window.preloaded).map(c => c.clip_id)")
    assert clips == ["test-walk", "test-short"]
    again = page.evaluate(
        """async () => {
        const p = await TSPlayer.fromUrl(document.getElementById('player'), '/clips/short');
        return [p.clip.clip_id, TSPlayer.isCached('/clips/short'), TSPlayer.get(p.canvas) === p];
    }"""
    )
    assert again == ["test-short", True, True]
    assert walk_site.requests.count("/clips/walk") == 1
    assert walk_site.requests.count("/clips/short") == 1


def test_a_malformed_clip_is_refused_with_a_clear_error(walk_site: PlayerSite) -> None:
    page = walk_site.open()
    bad = dict(walk_site.clips["short"])
    bad["frames"] = [row[:-3] for row in bad["frames"]]
    message = page.evaluate(
        """clip => {
        try { TSPlayer.load(document.getElementById('player'), clip); return null; }
        catch (e) { return e.message; }
    }""",
        bad,
    )
    assert message is not None
    assert "frame 0 has 63 numbers, expected 3 * 22 = 66" in message
    assert page.evaluate("window.__errors.length") == 1
    assert page.locator("#player").get_attribute("data-state") == "error"
    assert "could not be loaded" in page.locator("#status").inner_text()
    missing = page.evaluate(
        """async () => {
        const canvas = document.getElementById('player');
        try { await TSPlayer.fromUrl(canvas, '/clips/nope'); return null; }
        catch (e) { return e.message; }
    }"""
    )
    assert missing is not None
    assert "answered 404" in missing
    assert page.evaluate("window.__errors.length") == 2


def test_space_toggles_only_when_replays_are_allowed(
    walk_site: PlayerSite, fake_vsync: Callable[..., None]
) -> None:
    fake_vsync(60.0)
    page = walk_site.open(replay=True)
    walk_site.load("short")
    page.evaluate("window.__vsync.pause(); player.play()")
    page.keyboard.press("Space")
    assert page.evaluate("player.state") == "paused"
    page.keyboard.press("Space")
    assert page.evaluate("player.state") == "playing"
    page.evaluate("window.__vsync.resume()")
    first = wait_ended(page, 1)[0]
    assert "watch it again" in page.locator("#status").inner_text()
    page.keyboard.press("Space")  # after the end: plays again from the start
    second = wait_ended(page, 2)[1]
    assert (first["play_count"], second["play_count"]) == (1, 2)
    assert second["frames_drawn"] + second["frames_dropped"] == 12


def test_space_does_nothing_when_replays_are_not_allowed(
    walk_site: PlayerSite, fake_vsync: Callable[..., None]
) -> None:
    fake_vsync(60.0)
    page = walk_site.open(replay=False)
    walk_site.load("short")
    page.evaluate("window.__vsync.pause(); player.play()")
    page.keyboard.press("Space")
    assert page.evaluate("player.state") == "playing"
    page.evaluate("window.__vsync.resume()")
    wait_ended(page, 1)
    page.keyboard.press("Space")
    page.wait_for_timeout(200)
    assert page.evaluate("[player.state, player.replay(), window.__ended.length]") == [
        "finished",
        False,
        1,
    ]


@pytest.mark.browser_context_args(device_scale_factor=2)
def test_device_pixel_ratio_and_resizing(walk_site: PlayerSite, artifacts: Path) -> None:
    page = walk_site.open(width=640, height=400)
    walk_site.load("walk")
    size = page.evaluate(
        "() => { const c = document.getElementById('player');"
        " return [c.width, c.height, c.clientWidth, c.clientHeight]; }"
    )
    assert size == [1280, 800, 640, 400]
    page.set_viewport_size({"width": 420, "height": 700})
    page.wait_for_function(
        "() => document.getElementById('player').width < 1000", polling=50, timeout=5000
    )
    w, h, cw, ch = page.evaluate(
        "() => { const c = document.getElementById('player');"
        " return [c.width, c.height, c.clientWidth, c.clientHeight]; }"
    )
    assert w == round(cw * 2)
    assert abs(h - w * 400 / 640) <= 1
    assert abs(ch - cw * 400 / 640) <= 1
    image = canvas_png(page)
    image.save(artifacts / "player-dpr2-narrow.png")
    assert_figure_in_frame(image, "dpr 2, narrow")
    page.set_viewport_size({"width": 1000, "height": 700})
    # layout (clientWidth) changes first; the player resizes its backing store on the next
    # resize callback, so wait for both rather than reading the width in between
    page.wait_for_function(
        "() => { const c = document.getElementById('player');"
        " return c.clientWidth === 640 && c.width === 1280; }",
        polling=50,
        timeout=5000,
    )
    assert page.evaluate("document.getElementById('player').height") == 800


def test_a_pixel_ratio_change_alone_resizes_the_backing_store(walk_site: PlayerSite) -> None:
    page = walk_site.open(width=640, height=400)
    walk_site.load("walk")
    backing = (
        "() => [document.getElementById('player').width, document.getElementById('player').height]"
    )
    assert page.evaluate(backing) == [640, 400]
    cdp = page.context.new_cdp_session(page)
    cdp.send(
        "Emulation.setDeviceMetricsOverride",
        {"width": 1000, "height": 800, "deviceScaleFactor": 3, "mobile": False},
    )
    page.wait_for_function(
        "() => document.getElementById('player').width === 1920", polling=50, timeout=5000
    )
    assert page.evaluate(backing) == [1920, 1200]
    assert page.evaluate("document.getElementById('player').clientWidth") == 640
    assert_figure_in_frame(canvas_png(page), "dpr 3")


def test_the_canvas_label_tells_the_state_but_not_the_clip(walk_site: PlayerSite) -> None:
    page = walk_site.open()
    page.evaluate(
        "() => document.getElementById('player').setAttribute('aria-label', 'A moving figure')"
    )
    walk_site.load("short")
    canvas = page.locator("#player")
    assert canvas.get_attribute("aria-label") == "A moving figure (Ready to play)"
    page.evaluate("player.play()")
    wait_ended(page)
    assert canvas.get_attribute("aria-label") == "A moving figure (Finished)"
    walk_site.load("walk")  # a new player on the same canvas keeps the page's label
    assert canvas.get_attribute("aria-label") == "A moving figure (Ready to play)"
    assert canvas.get_attribute("role") == "img"


def test_the_player_page_loads_from_its_origin(walk_site: PlayerSite) -> None:
    page = walk_site.open()
    assert page.url.startswith(ORIGIN)
    assert page.evaluate("typeof TSPlayer.load") == "function"
    assert page.evaluate("TSPlayer.FORMAT") == "transition-study/player-clip"
