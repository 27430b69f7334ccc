"""A fake origin for the player tests, served by request interception (no server needed):
a test page with one canvas, app/static/js/player.js, and clip JSONs held in memory."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from playwright.sync_api import Page, Route

PLAYER_JS = Path(__file__).resolve().parents[2] / "app" / "static" / "js" / "player.js"
ORIGIN = "http://player.test"


PAGE_HTML = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>player test</title>
<style>
  body {{ margin: 0; padding: 8px; background: #fbfbfa; font-family: sans-serif; }}
  canvas {{ max-width: 100%; height: auto; border: 1px solid #c9d1d9; display: block; }}
</style></head>
<body>
  <canvas id="player" width="{width}" height="{height}" data-status-id="status"
          data-allow-replay="{replay}"></canvas>
  <p id="status" role="status" aria-live="polite"></p>
  <script src="/static/js/player.js"></script>
  <script>
    window.__ended = [];
    window.__errors = [];
    const canvas = document.getElementById("player");
    canvas.addEventListener("clip-ended", (e) => window.__ended.push(e.detail));
    canvas.addEventListener("clip-error", (e) => window.__errors.push(e.detail));
  </script>
</body></html>
"""


@dataclass
class PlayerSite:
    """A fake origin served by request interception: the test page, player.js and clips."""

    page: Page
    clips: dict[str, Any] = field(default_factory=dict)
    requests: list[str] = field(default_factory=list)
    held: list[Route] = field(default_factory=list)
    hold_clips: bool = False

    def _handle(self, route: Route) -> None:
        url = route.request.url
        path = url[len(ORIGIN) :].split("?", 1)[0]
        self.requests.append(path)
        if path.startswith("/page"):
            params = (
                dict(p.split("=", 1) for p in url.split("?", 1)[1].split("&")) if "?" in url else {}
            )
            html = PAGE_HTML.format(
                width=params.get("w", "640"),
                height=params.get("h", "400"),
                replay=params.get("replay", "false"),
            )
            route.fulfill(status=200, content_type="text/html", body=html)
        elif path == "/static/js/player.js":
            route.fulfill(
                status=200, content_type="text/javascript", body=PLAYER_JS.read_text("utf-8")
            )
        elif path.startswith("/clips/") and path[len("/clips/") :] in self.clips:
            if self.hold_clips:
                self.held.append(route)
                return
            body = json.dumps(self.clips[path[len("/clips/") :]])
            route.fulfill(status=200, content_type="application/json", body=body)
        else:
            route.fulfill(status=404, content_type="application/json", body='{"status": 404}')

    def release(self) -> None:
        """Answer the clip requests held back while ``hold_clips`` was set."""
        self.hold_clips = False
        while self.held:
            route = self.held.pop(0)
            path = route.request.url[len(ORIGIN) :].split("?", 1)[0]
            body = json.dumps(self.clips[path[len("/clips/") :]])
            route.fulfill(status=200, content_type="application/json", body=body)

    def open(self, *, width: int = 640, height: int = 400, replay: bool = False) -> Page:
        self.page.goto(f"{ORIGIN}/page?w={width}&h={height}&replay={'true' if replay else 'false'}")
        return self.page

    def load(self, name: str) -> None:
        """``TSPlayer.load`` the clip ``name`` into the page's canvas (as ``window.player``)."""
        self.page.evaluate(
            "clip => { window.player = TSPlayer.load(document.getElementById('player'), clip); }",
            self.clips[name],
        )

    def ended(self) -> list[dict[str, Any]]:
        result: list[dict[str, Any]] = self.page.evaluate("window.__ended")
        return result
