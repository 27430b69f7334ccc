"""pyproject.toml uses the SPDX licence string (the table form is deprecated by setuptools)."""

from __future__ import annotations

import tomllib
from pathlib import Path

PYPROJECT = Path(__file__).resolve().parents[3] / "pyproject.toml"


def test_license_is_an_spdx_string() -> None:
    data = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))
    assert data["project"]["license"] == "MIT"
    requires = data["build-system"]["requires"]
    assert "setuptools>=77" in requires  # the first setuptools that reads SPDX strings
