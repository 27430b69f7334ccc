"""Real BVH files from ``../shared/mocap`` (never copied into the repo).

The directory is ``$TS_MOCAP_DIR`` when set, else ``<repo>/../shared/mocap``. Tests that use
the ``mocap_dir`` or ``mocap_files`` fixtures skip, with the path in the reason, when it is
absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]


def mocap_path() -> Path:
    """Where the shared mocap files should be (whether or not they are there)."""
    env = os.environ.get("TS_MOCAP_DIR")
    return Path(env) if env else REPO_ROOT / ".." / "shared" / "mocap"


def list_mocap_files(directory: Path) -> list[Path]:
    """The ``*.bvh`` files of ``directory``, sorted by name."""
    return sorted(directory.glob("*.bvh"))


@pytest.fixture(scope="session")
def mocap_dir() -> Path:
    """The shared mocap directory; skips the test when it is absent."""
    path = mocap_path()
    if not path.is_dir():
        pytest.skip(reason=f"../shared/mocap not found (looked in {path}; set TS_MOCAP_DIR)")
    return path


@pytest.fixture(scope="session")
def mocap_files(mocap_dir: Path) -> list[Path]:
    """Every BVH file in the shared mocap directory, sorted by name."""
    return list_mocap_files(mocap_dir)
