from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import SecretStr, ValidationError

from app.settings import PACKAGED_DEMO_STUDY, Settings


def test_defaults_work_without_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The default database and data folder are the checkout's var/, from any directory."""
    for name in ("TS_DATABASE_URL", "TS_SECRET_KEY", "TS_ENVIRONMENT", "TS_STUDY_FILE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.delenv("TS_DATA_DIR", raising=False)
    monkeypatch.chdir(tmp_path)
    s = Settings(_env_file=None)  # type: ignore[call-arg]
    checkout = Path(__file__).resolve().parents[3]
    assert s.database_url == f"sqlite:///{checkout / 'var' / 'transition-study.db'}"
    assert s.data_dir == checkout / "var"
    assert s.study_file == PACKAGED_DEMO_STUDY
    assert s.study_file.exists()
    assert s.stimuli_dir.parts[-2:] == ("var", "stimuli")


def test_environment_prefix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TS_DATABASE_URL", "postgresql+psycopg://u@h/db")
    assert Settings(_env_file=None).database_url == "postgresql+psycopg://u@h/db"  # type: ignore[call-arg]


def test_production_refuses_dev_secret() -> None:
    with pytest.raises(ValidationError, match="TS_SECRET_KEY is the development default"):
        Settings(environment="production", _env_file=None)  # type: ignore[call-arg]
    with pytest.raises(ValidationError, match="at least 32 characters"):
        Settings(environment="production", secret_key=SecretStr("short"), _env_file=None)  # type: ignore[call-arg]
    ok = Settings(environment="production", secret_key=SecretStr("x" * 40), _env_file=None)  # type: ignore[call-arg]
    assert ok.environment == "production"
