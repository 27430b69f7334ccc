"""A throw-away PostgreSQL cluster for the ``pg`` tests (or TS_TEST_PG_URL when set).

initdb/pg_ctl refuse to run as root, so as root the cluster is created and run as the
``postgres`` user. Without PostgreSQL binaries the tests are skipped, unless
TS_REQUIRE_PG=1 (CI), where that is a failure."""

from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

import psycopg
import pytest

from app.settings import Settings

TEST_SECRET = "test-secret-0123456789abcdef0123456789"


def _bin_dir() -> Path | None:
    found = shutil.which("initdb")
    if found:
        return Path(found).resolve().parent
    candidates = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    return Path(candidates[-1]).parent if candidates else None


def _unavailable(reason: str) -> None:
    if os.environ.get("TS_REQUIRE_PG") == "1":
        pytest.fail(f"TS_REQUIRE_PG=1 but {reason}")
    pytest.skip(reason)


def _as_cluster_user(args: list[str]) -> list[str]:
    return ["runuser", "-u", "postgres", "--", *args] if os.geteuid() == 0 else args


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _run(args: list[str]) -> None:
    done = subprocess.run(args, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed:\n{done.stdout}\n{done.stderr}")


@pytest.fixture(scope="session")
def pg_server_url() -> Iterator[str]:
    """``postgresql+psycopg://user@host:port`` of a running server (no database name)."""
    given = os.environ.get("TS_TEST_PG_URL")
    if given:
        yield given.rsplit("/", 1)[0]
        return
    bin_dir = _bin_dir()
    if bin_dir is None:
        _unavailable("no PostgreSQL binaries (initdb) found; set TS_TEST_PG_URL or install them")
    assert bin_dir is not None
    root = Path(tempfile.mkdtemp(prefix="ts-pg-"))
    data = root / "data"
    if os.geteuid() == 0:
        shutil.chown(root, user="postgres", group="postgres")
    port = _free_port()
    initdb, pg_ctl = str(bin_dir / "initdb"), str(bin_dir / "pg_ctl")
    _run(_as_cluster_user([initdb, "-D", str(data), "-A", "trust", "-U", "postgres", "-E", "UTF8"]))
    options = f"-p {port} -k {root} -c listen_addresses=127.0.0.1 -c fsync=on"
    start = [pg_ctl, "-D", str(data), "-o", options, "-l", str(root / "log"), "-w", "start"]
    _run(_as_cluster_user(start))
    try:
        yield f"postgresql+psycopg://postgres@127.0.0.1:{port}"
    finally:
        subprocess.run(
            _as_cluster_user([pg_ctl, "-D", str(data), "-m", "fast", "-w", "stop"]),
            capture_output=True,
            check=False,
        )
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture
def pg_settings(pg_server_url: str, tmp_path: Path) -> Iterator[Settings]:
    """Settings on a fresh, empty database of the test server (dropped afterwards)."""
    name = "ts_" + uuid.uuid4().hex[:12]
    plain = pg_server_url.replace("postgresql+psycopg://", "postgresql://")
    with psycopg.connect(f"{plain}/postgres", autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    yield Settings(
        database_url=f"{pg_server_url}/{name}",
        data_dir=tmp_path / "var",
        secret_key=TEST_SECRET,  # type: ignore[arg-type]
        environment="test",
    )
    with psycopg.connect(f"{plain}/postgres", autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
