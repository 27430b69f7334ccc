"""The house rules of the source tree: no Python module over 500 lines in the three packages."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MAX_LINES = 500
# A generated or data-only module may be longer; it says why in a comment and is listed here.
EXEMPT: frozenset[str] = frozenset()


def _modules() -> list[Path]:
    return sorted(p for pkg in ("stimuli", "analysis", "app") for p in (ROOT / pkg).rglob("*.py"))


def test_the_packages_have_modules() -> None:
    assert len(_modules()) > 50


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_is_longer_than_500_lines(path: Path) -> None:
    rel = str(path.relative_to(ROOT))
    n = len(path.read_text(encoding="utf-8").splitlines())
    assert rel in EXEMPT or n <= MAX_LINES, f"{rel} has {n} lines (at most {MAX_LINES}): split it"


def test_app_has_no_module_outside_its_wings() -> None:
    # app/ holds the entry points and the base; everything else lives in a wing
    loose = {p.name for p in (ROOT / "app").glob("*.py")}
    allowed = {"__init__.py", "main.py", "cli.py", "settings.py", "errors.py", "security.py"}
    assert loose <= allowed, f"move into a wing: {sorted(loose - allowed)}"
