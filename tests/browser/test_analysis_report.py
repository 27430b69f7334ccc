"""The analysis report renders in a real browser: its plots load as images and are not blank."""

from __future__ import annotations

import io
from pathlib import Path

from PIL import Image
from playwright.sync_api import Page

import analysis


def test_report_renders_with_real_images(page: Page, tmp_path: Path, artifacts: Path) -> None:
    responses = analysis.simulate_responses(26, effect=0.6, seed=11)
    html = tmp_path / "report.html"
    analysis.render_report(responses, html, json_path=tmp_path / "report.json")
    page.set_viewport_size({"width": 1100, "height": 900})
    page.goto(html.as_uri())
    assert "Mixed-design ANOVA" in page.content()
    images = page.locator("img")
    assert images.count() >= 4
    for k in range(images.count()):
        img = images.nth(k)
        img.scroll_into_view_if_needed()
        # decoded by the browser: a broken or empty data URI has naturalWidth 0
        width = img.evaluate("el => el.complete ? el.naturalWidth : 0")
        assert width > 100, f"image {k} did not decode in the browser"
        shot = Image.open(io.BytesIO(img.screenshot())).convert("RGB")
        colours = shot.getcolors(maxcolors=1 << 20) or []
        assert len(colours) > 10, f"image {k} is blank or nearly so"
    page.screenshot(path=str(artifacts / "analysis-report.png"), full_page=True)
    table_text = page.locator("table").first.inner_text()
    assert table_text.strip(), "the first table of the report is empty"
