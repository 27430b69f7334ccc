"""Schemathesis over the app's own OpenAPI document, in-process (ASGI, no network), as an
anonymous visitor, as a participant and as a logged-in experimenter: no request may get a 5xx
or a status code the document does not declare for that operation.

The default run is small and reproducible (derandomized, ``TS_FUZZ_EXAMPLES`` examples per
operation and identity, default 5); ``make fuzz`` runs it with more examples."""

from __future__ import annotations

import logging
import os
import re
import warnings
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from experimenter_support import add_user, login_form
from fake_clips import fake_stimulus_set
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.experimenter.auth import SESSION_COOKIE
from app.main import create_app
from app.security import token_cookie
from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.migrate import upgrade_database
from app.study.seeding import seed_study
from app.study.study_file import load_study

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import schemathesis
    from fastapi.testclient import TestClient
    from schemathesis import GenerationMode

EXAMPLES = int(os.environ.get("TS_FUZZ_EXAMPLES", "5"))
IDENTITIES = ("anonymous", "participant", "experimenter")
SKIPPED = {("experimenter", "POST", "/dashboard/logout")}  # would end the session under test
_META_RE = re.compile(r'<meta name="csrf-token" content="([^"]+)">')


@dataclass
class Target:
    app: Any
    schema: Any
    headers: dict[str, dict[str, str]] = field(default_factory=dict)
    cookies: dict[str, dict[str, str]] = field(default_factory=dict)


@pytest.fixture(scope="module")
def target(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Target]:
    base: Path = tmp_path_factory.mktemp("fuzz")
    cfg = Settings(
        database_url=f"sqlite:///{base}/study.db",
        data_dir=base / "var",
        secret_key="fuzz-secret-0123456789abcdef0123456789",  # type: ignore[arg-type]
        environment="test",
    )
    upgrade_database(cfg)
    engine = make_engine(cfg)
    with make_sessionmaker(engine)() as session:
        config = load_study(cfg.study_file)
        seed_study(session, cfg, config, source_path=cfg.study_file, builder=fake_stimulus_set)
    engine.dispose()
    add_user(cfg, "alice")
    app = create_app(cfg)
    with TestClient(app, follow_redirects=False) as http:
        assert login_form(http, "alice", "correct horse battery").status_code == 303
        csrf = _META_RE.search(http.get("/dashboard").text)
        assert csrf
        session_token = http.cookies[SESSION_COOKIE]
    with TestClient(app, follow_redirects=False) as http:
        enrolled = http.post("/s/demo/start?participant=fuzz", data={"agree": "yes"})
        assert enrolled.status_code == 303
        participant_token = http.cookies[token_cookie("demo")]
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    yield Target(
        app=app,
        schema=schema,
        headers={
            "anonymous": {},
            "participant": {"x-participant-token": participant_token},
            "experimenter": {"x-csrf-token": csrf.group(1)},
        },
        cookies={
            "anonymous": {},
            "participant": {token_cookie("demo"): participant_token},
            "experimenter": {SESSION_COOKIE: session_token},
        },
    )
    app.state.engine.dispose()


def _declared(operation: Any) -> set[str]:
    return set(operation.definition.raw.get("responses", {}))


FUZZ_SETTINGS = settings(
    max_examples=EXAMPLES,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=list(HealthCheck),
)


def _checker(
    target: Target, identity: str, declared: set[str], problems: list[str], seen: Counter[int]
) -> Any:
    """A hypothesis test that sends one case as ``identity`` and notes what is wrong."""

    def check(case: Any) -> None:
        response = case.call(headers=target.headers[identity], cookies=target.cookies[identity])
        status = response.status_code
        seen[status] += 1
        where = f"{identity}: {case.method} {case.formatted_path} -> {status}"
        if status >= 500:
            problems.append(f"{where} (server error: {response.text[:200]})")
        elif str(status) not in declared and "default" not in declared:
            problems.append(f"{where} (not declared; declared {sorted(declared)})")

    return check


def _fuzz(target: Target, identity: str) -> tuple[list[str], Counter[int]]:
    """Run every operation up to ``EXAMPLES`` times as ``identity``; the problems found and
    how often each status came back."""
    problems: list[str] = []
    seen: Counter[int] = Counter()
    for result in target.schema.get_all_operations():
        operation = result.ok()
        if (identity, operation.method.upper(), operation.path) in SKIPPED:
            continue
        check = _checker(target, identity, _declared(operation), problems, seen)
        cases = st.one_of(
            operation.as_strategy(GenerationMode.POSITIVE),
            operation.as_strategy(GenerationMode.NEGATIVE),
        )
        FUZZ_SETTINGS(given(case=cases)(check))()
    return problems, seen


@pytest.mark.parametrize("identity", IDENTITIES)
def test_no_server_error_and_no_undeclared_status(target: Target, identity: str) -> None:
    problems, seen = _fuzz(target, identity)
    logging.getLogger(__name__).warning(
        "%s: %d requests, statuses %s", identity, sum(seen.values()), dict(sorted(seen.items()))
    )
    assert not problems, "\n".join(sorted(set(problems))[:40])
    n_operations = sum(1 for _ in target.schema.get_all_operations())
    assert sum(seen.values()) >= n_operations  # every operation was called
    if identity == "experimenter":  # the session works: pages answered, not only 401s
        assert seen[200] > 0
