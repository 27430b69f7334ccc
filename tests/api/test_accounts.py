"""Experimenter accounts on the dashboard: invite (one-time link sets the password), reset a
password (old one stops working, sessions end), disable and enable; each audit-logged; the
links work once and expire; ``create-user`` keeps working beside them."""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from datetime import timedelta

import pytest
from experimenter_support import PASSWORD, Session, add_user, login_form
from fastapi.testclient import TestClient
from sqlalchemy import select

from app.settings import Settings
from app.storage.db import make_engine, make_sessionmaker
from app.storage.models import AuditEntry, Experimenter, utcnow

NEW_PASSWORD = "a brand new password"
_LINK_RE = re.compile(r'<code id="setup-url">https?://[^/]+(/dashboard/setup/[^<]+)</code>')


@pytest.fixture
def admin(seeded: Settings, app_client: Callable[[Settings], TestClient]) -> Iterator[Session]:
    add_user(seeded)
    with app_client(seeded) as http:
        s = Session(http)
        s.login()
        yield s


def _link(page_text: str) -> str:
    match = _LINK_RE.search(page_text)
    assert match, page_text
    return match.group(1)


def _account_id(settings: Settings, username: str) -> int:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            user = session.scalars(
                select(Experimenter).where(Experimenter.username == username)
            ).one()
            return user.id
    finally:
        engine.dispose()


def _audit(settings: Settings) -> list[tuple[str, str, str | None]]:
    engine = make_engine(settings)
    try:
        with make_sessionmaker(engine)() as session:
            return [
                (e.actor, e.action, e.subject)
                for e in session.scalars(select(AuditEntry).order_by(AuditEntry.id))
            ]
    finally:
        engine.dispose()


def _set_password(http: TestClient, path: str, password: str, repeat: str | None = None) -> int:
    return http.post(path, data={"password": password, "repeat": repeat or password}).status_code


def test_invite_then_the_link_sets_the_password_once(
    admin: Session, seeded: Settings, app_client: Callable[[Settings], TestClient]
) -> None:
    page = admin.post("/dashboard/accounts/invite", data={"username": "bob"})
    assert page.status_code == 200
    path = _link(page.text)
    with app_client(seeded) as other:
        # before the link is used, no password logs bob in
        assert login_form(other, "bob", "").status_code == 401
        form = other.get(path)
        assert form.status_code == 200
        assert "Choose a password for bob" in form.text
        assert _set_password(other, path, NEW_PASSWORD, "something else") == 422
        assert _set_password(other, path, "short") == 422
        assert _set_password(other, path, NEW_PASSWORD) == 303
        assert other.get(path).status_code == 404  # used once
        assert _set_password(other, path, "another password here") == 404
        assert login_form(other, "bob", NEW_PASSWORD).status_code == 303
    listing = admin.get("/dashboard/accounts").text
    assert 'data-user="bob"' in listing
    assert ("alice", "invite_user", "bob") in _audit(seeded)
    assert ("bob", "set_password", "bob") in _audit(seeded)
    again = admin.post("/dashboard/accounts/invite", data={"username": "bob"})
    assert again.status_code == 409
    bad = admin.post("/dashboard/accounts/invite", data={"username": "no spaces"})
    assert bad.status_code == 422


def test_reset_ends_the_old_password_and_sessions(
    admin: Session, seeded: Settings, app_client: Callable[[Settings], TestClient]
) -> None:
    add_user(seeded, "carol")
    with app_client(seeded) as carol_http:
        carol = Session(carol_http)
        carol.login("carol")
        assert carol.get("/dashboard").status_code == 200
        page = admin.post(f"/dashboard/accounts/{_account_id(seeded, 'carol')}/reset")
        path = _link(page.text)
        assert carol.get("/dashboard").status_code == 303  # the session ended
        carol_http.cookies.clear()
        assert login_form(carol_http, "carol", PASSWORD).status_code == 401
        assert _set_password(carol_http, path, NEW_PASSWORD) == 303
        assert login_form(carol_http, "carol", NEW_PASSWORD).status_code == 303
    assert ("alice", "reset_password", "carol") in _audit(seeded)


def test_disable_refuses_logins_and_ends_sessions_then_enable(
    admin: Session, seeded: Settings, app_client: Callable[[Settings], TestClient]
) -> None:
    add_user(seeded, "dave")
    dave_id = _account_id(seeded, "dave")
    with app_client(seeded) as dave_http:
        dave = Session(dave_http)
        dave.login("dave")
        resp = admin.post(f"/dashboard/accounts/{dave_id}/disabled", data={"state": "on"})
        assert resp.status_code == 303
        assert dave.get("/dashboard").status_code == 303  # logged out
        dave_http.cookies.clear()
        refused = login_form(dave_http, "dave", PASSWORD)
        assert refused.status_code == 401
        assert "this account is disabled" in refused.text
        assert "disabled" in admin.get("/dashboard/accounts").text
        again = admin.post(f"/dashboard/accounts/{dave_id}/disabled", data={"state": "on"})
        assert again.status_code == 409
        assert (
            admin.post(f"/dashboard/accounts/{dave_id}/disabled", data={"state": "off"})
        ).status_code == 303
        assert login_form(dave_http, "dave", PASSWORD).status_code == 303
    own = admin.post(
        f"/dashboard/accounts/{_account_id(seeded, 'alice')}/disabled", data={"state": "on"}
    )
    assert own.status_code == 409
    assert "your own account" in own.text
    assert admin.get("/dashboard").status_code == 200
    actions = [a for a in _audit(seeded) if a[2] == "dave"]
    assert actions == [("alice", "disable_user", "dave"), ("alice", "enable_user", "dave")]
    assert admin.post("/dashboard/accounts/9999/disabled", data={"state": "on"}).status_code == (
        404
    )


def test_an_expired_or_unknown_link_is_refused(
    admin: Session, seeded: Settings, client: TestClient
) -> None:
    path = _link(admin.post("/dashboard/accounts/invite", data={"username": "erin"}).text)
    engine = make_engine(seeded)
    try:
        with make_sessionmaker(engine)() as session:
            user = session.scalars(
                select(Experimenter).where(Experimenter.username == "erin")
            ).one()
            user.setup_expires_at = utcnow() - timedelta(seconds=1)
            session.commit()
    finally:
        engine.dispose()
    assert client.get(path).status_code == 404
    assert _set_password(client, path, NEW_PASSWORD) == 404
    assert client.get("/dashboard/setup/not-a-token").status_code == 404
    assert client.get("/dashboard/setup/" + "x" * 300).status_code == 404
