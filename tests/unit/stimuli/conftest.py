"""Shared fixtures for the motion-library unit tests: hand-written BVH files and oracles."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from bvh_fixtures import BVH_DIR, fixture_bytes

FloatArray = npt.NDArray[np.float64]


def _raw_channels(text: str) -> FloatArray:
    """Every number after the ``Frame Time`` line, in file order: an oracle independent of
    :mod:`stimuli.bvh` (plain ``str.split``)."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    start = next(k for k, line in enumerate(lines) if line.strip().lower().startswith("frame time"))
    return np.array(" ".join(lines[start + 1 :]).split(), dtype=np.float64)


@pytest.fixture(scope="session")
def bvh_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of the tiny hand-written BVH files and malformed variants, as ``*.bvh``."""
    out = tmp_path_factory.mktemp("bvh-fixtures")
    for stored in BVH_DIR.glob("*.bvh.txt"):
        (out / stored.name.removesuffix(".txt")).write_bytes(stored.read_bytes())
    return out


@pytest.fixture(scope="session")
def tiny_text() -> str:
    """A 4-joint, 3-frame skeleton in centimetres (tabs, LF, one rotation order)."""
    return fixture_bytes("tiny.bvh").decode("utf-8")


@pytest.fixture(scope="session")
def raw_channels() -> Callable[[str], FloatArray]:
    """Parse the raw channel numbers of BVH text (flattened ``(N * C,)``)."""
    return _raw_channels
