"""The on-disk CSV fixture: loads through load_responses and matches its generating script."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.schema import load_responses
from analysis.simulate import simulate_responses
from analysis.study import analyze

FIXTURE = Path(__file__).resolve().parents[2] / "data" / "analysis" / "responses_small.csv"


def test_fixture_loads_and_analyses() -> None:
    df = load_responses(FIXTURE)
    assert len(df) == 8 * 10
    assert (df.loc[df.item_kind == "comparison", "cost_function"] == "").all()
    res = analyze(df)
    assert res.n_participants == 8


def test_fixture_matches_its_script() -> None:
    regenerated = simulate_responses(8, effect=0.6, seed=11, study_id="fixture")
    on_disk = pd.read_csv(FIXTURE)
    pd.testing.assert_frame_equal(on_disk, regenerated, check_dtype=False)
