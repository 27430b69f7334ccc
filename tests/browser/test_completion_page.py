"""The completion page in a phone browser: the code, a working copy button (44 px) and what to
do next."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from participant import BrowserParticipant
from playwright.sync_api import Browser, expect

from app.settings import Settings

pytestmark = pytest.mark.browser
StartServer = Callable[[Settings], Any]


@pytest.mark.parametrize("study", [10], indirect=True, ids=["10-frame-clips"])
def test_copy_button_copies_the_completion_code(
    browser: Browser, study: Settings, live_server: StartServer
) -> None:
    server = live_server(study)
    context = browser.new_context(viewport={"width": 390, "height": 844}, is_mobile=True)
    context.grant_permissions(["clipboard-read", "clipboard-write"], origin=server.url)
    try:
        bot = BrowserParticipant(context.new_page(), server.url)
        bot.start("copier")
        bot.run_to("done")
        page = bot.page
        expect(page.locator("#completion-code")).to_have_text("TS-DEMO-2003")
        expect(page.get_by_role("heading", name="What to do next")).to_be_visible()
        page.locator("#copy-code").click()
        expect(page.locator("#copy-status")).to_have_text(
            "Copied. Paste it on the recruitment site."
        )
        assert page.evaluate("navigator.clipboard.readText()") == "TS-DEMO-2003"
        box = page.locator("#copy-code").bounding_box()
        assert box is not None
        assert box["height"] >= 44
    finally:
        context.close()
