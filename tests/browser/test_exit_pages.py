"""The exit pages in a browser: the screened-out code on the exclusion page (the completion
page and its copy button: test_completion_page.py)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from participant import BrowserParticipant
from playwright.sync_api import Browser, expect

from app.settings import Settings

pytestmark = pytest.mark.browser
StartServer = Callable[[Settings], Any]


def test_screened_out_participant_sees_the_screened_out_code(
    browser: Browser, study: Settings, live_server: StartServer
) -> None:
    server = live_server(study)
    context = browser.new_context(viewport={"width": 1366, "height": 657})
    try:
        bot = BrowserParticipant(context.new_page(), server.url)
        bot.start("screened-browser")
        bot.consent()
        bot.screening({"adult": "yes", "colour_vision": "no", "animation_experience": "no"})
        assert bot.step == "excluded"
        expect(bot.page.locator("#screened-out-code")).to_have_text("TS-DEMO-SCREENED")
        expect(bot.page.locator("#withdraw-link")).to_have_count(0)
    finally:
        context.close()
