"""Where the hand-written BVH fixtures live and how to read one.

They are stored as ``NAME.bvh.txt`` in ``tests/data/bvh`` (so the repository tracks no ``.bvh``
files: that rule keeps the real clips of ../shared/mocap out of it); the ``bvh_dir`` fixture
lays them out as ``NAME.bvh`` files in a temporary folder.
"""

from __future__ import annotations

from pathlib import Path

BVH_DIR = Path(__file__).resolve().parents[2] / "data" / "bvh"


def fixture_bytes(name: str) -> bytes:
    """The bytes of the hand-written fixture ``name`` (e.g. ``"tiny.bvh"``)."""
    return (BVH_DIR / f"{name}.txt").read_bytes()
