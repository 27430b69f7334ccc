"""How a printed hint should call ``transition-study`` so that it runs as printed."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path


def program() -> str:
    """The command to type: ``transition-study`` when that name on PATH is this program,
    else the console script's path (relative to the current directory when inside it, e.g.
    ``.venv/bin/transition-study`` in the checkout), else ``python -m app.cli``."""
    script = Path(sys.executable).parent / "transition-study"
    if not script.is_file():
        return f"{sys.executable} -m app.cli"
    found = shutil.which("transition-study")
    if found is not None and Path(found).resolve() == script.resolve():
        return "transition-study"
    try:
        relative = script.absolute().relative_to(Path.cwd())
    except ValueError:
        return str(script.absolute())
    return str(relative) if os.sep in str(relative) else f".{os.sep}{relative}"
