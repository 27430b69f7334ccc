"""The pages' static files from memory: the same responses as Starlette's StaticFiles, an
edited file served new at once, 304 for a cached copy, nothing outside the directory."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from starlette.applications import Starlette
from starlette.routing import Mount
from starlette.staticfiles import StaticFiles

from app.main import PACKAGE_DIR
from app.participant import static_assets
from app.participant.static_assets import CachedStaticFiles
from app.settings import Settings


def _client(directory: Path) -> TestClient:
    return TestClient(Starlette(routes=[Mount("/static", CachedStaticFiles(directory=directory))]))


def test_the_app_serves_its_scripts_as_staticfiles_does(
    app_client: Callable[[Settings], TestClient], settings: Settings
) -> None:
    plain = TestClient(
        Starlette(routes=[Mount("/static", StaticFiles(directory=PACKAGE_DIR / "static"))])
    )
    with app_client(settings) as client:
        for name in ("js/study.js", "js/player.js", "css/study.css"):
            ours, theirs = client.get(f"/static/{name}"), plain.get(f"/static/{name}")
            assert ours.status_code == theirs.status_code == 200
            assert ours.content == theirs.content == (PACKAGE_DIR / "static" / name).read_bytes()
            for header in ("content-type", "content-length", "etag", "last-modified"):
                assert ours.headers[header] == theirs.headers[header], header
            assert ours.headers["x-content-type-options"] == "nosniff"  # the app's headers
            again = client.get(f"/static/{name}", headers={"if-none-match": ours.headers["etag"]})
            assert again.status_code == 304
            assert again.content == b""
            head = client.head(f"/static/{name}")
            assert head.status_code == 200
            assert head.content == b""
            assert head.headers["content-length"] == ours.headers["content-length"]
        assert client.get("/static/js/nothing.js").status_code == 404
        assert client.post("/static/js/study.js").status_code == 405


def test_an_edited_file_is_served_new(tmp_path: Path) -> None:
    asset = tmp_path / "a.js"
    asset.write_text("one();")
    client = _client(tmp_path)
    first = client.get("/static/a.js")
    assert first.text == "one();"
    asset.write_text("two(); two();")
    stat = asset.stat()
    os.utime(asset, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))
    second = client.get("/static/a.js")
    assert second.text == "two(); two();"
    assert second.headers["etag"] != first.headers["etag"]
    assert client.get("/static/a.js", headers={"if-none-match": first.headers["etag"]}).text == (
        "two(); two();"
    )


def test_nothing_outside_the_directory_and_large_files_stream(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    served = tmp_path / "static"
    served.mkdir()
    (tmp_path / "secret.txt").write_text("no")
    big = served / "big.bin"
    big.write_bytes(os.urandom(4096))
    client = _client(served)
    for path in ("/static/../secret.txt", "/static/%2e%2e/secret.txt", "/static//etc/passwd"):
        response = client.get(path)
        assert response.status_code == 404, path
        assert response.content != b"no"
    monkeypatch.setattr(static_assets, "MAX_CACHED_BYTES", 1024)
    response = client.get("/static/big.bin")
    assert response.status_code == 200
    assert response.content == big.read_bytes()
    assert response.headers["accept-ranges"] == "bytes"  # StaticFiles' own response


def test_the_directory_is_checked_once_when_made(tmp_path: Path) -> None:
    # StaticFiles checks it on the first request, in the thread pool, once per request that
    # arrives before that check finished (hundreds in a crowd); here it is done up front
    assert _client(tmp_path).app.routes[0].app.config_checked  # type: ignore[attr-defined]
    with pytest.raises(RuntimeError, match="does not exist"):
        CachedStaticFiles(directory=tmp_path / "missing")
