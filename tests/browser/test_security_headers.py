"""The security headers in a real browser: the participant pages run under the CSP without a
violation, refuse to be framed by another page, and the error page's "Go back" works without a
javascript: link (which the CSP forbids)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from playwright.sync_api import Browser, expect

from app.settings import Settings

pytestmark = pytest.mark.browser
Server = Any  # tests/conftest.py's LiveServer


def test_no_csp_violation_no_framing_and_a_working_back_link(
    browser: Browser, study: Settings, live_server: Callable[[Settings], Server]
) -> None:
    server = live_server(study)
    page = browser.new_context().new_page()
    violations: list[str] = []
    page.on(
        "console", lambda m: violations.append(m.text) if "Content Security" in m.text else None
    )
    page.goto(f"{server.url}/s/demo/start?participant=csp")  # the consent page (not enrolled)
    expect(page.locator("#agree")).to_be_visible()
    page.goto(f"{server.url}/no/such/page")
    page.get_by_role("link", name="Go back").click()
    page.wait_for_url(f"{server.url}/s/demo/start?participant=csp")
    assert violations == []
    # another page framing the login form (needs no cookie): the browser refuses to show it
    page.set_content(f'<iframe id="f" src="{server.url}/dashboard/login"></iframe>')
    page.wait_for_timeout(1500)
    assert page.frame_locator("#f").locator("form").count() == 0
