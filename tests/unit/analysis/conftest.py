"""Shared fixtures for the analysis tests."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from analysis.simulate import simulate_responses

REPO_ROOT = Path(__file__).resolve().parents[3]
REFERENCE_DIR = REPO_ROOT.parent / "shared" / "reference" / "anova"


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """The shared reference ANOVA cases (never copied into the repo)."""
    if not REFERENCE_DIR.is_dir():
        pytest.skip(
            reason=f"reference data not found at {REFERENCE_DIR} (../shared/reference/anova)"
        )
    return REFERENCE_DIR


@pytest.fixture
def responses() -> pd.DataFrame:
    """A valid simulated responses table (26 participants, SPEC §6 format)."""
    return simulate_responses(26, effect=0.6, seed=3)
