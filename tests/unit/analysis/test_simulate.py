"""analysis.simulate: valid, reproducible SPEC §6 tables with the requested effect."""

from __future__ import annotations

import pandas as pd
import pytest

from analysis.errors import AnalysisError
from analysis.schema import COLUMNS, validate_responses
from analysis.simulate import simulate_responses


def test_valid_and_balanced() -> None:
    df = simulate_responses(26, seed=1)
    assert list(df.columns) == list(COLUMNS)
    valid = validate_responses(df)
    per = valid.groupby("order")["participant_id"].nunique()
    assert per.to_dict() == {"optimized_first": 13, "original_first": 13}
    assert len(valid) == 26 * (2 * 4 + 2)


def test_reproducible_and_seed_dependent() -> None:
    pd.testing.assert_frame_equal(simulate_responses(10, seed=4), simulate_responses(10, seed=4))
    a = simulate_responses(10, seed=4)["rating"]
    b = simulate_responses(10, seed=5)["rating"]
    assert not a.equals(b)


def test_effect_direction() -> None:
    df = simulate_responses(200, effect=1.5, seed=2)
    real = df[df.item_id == "realistic"].groupby("cost_function")["rating"].mean()
    assert real["optimized"] - real["original"] > 1.0
    notice = df[df.item_id == "noticeable"].groupby("cost_function")["rating"].mean()
    assert notice["optimized"] < notice["original"]


def test_comparison_raw_coding() -> None:
    df = simulate_responses(8, seed=3)
    comp = df[df.item_kind == "comparison"]
    g2 = comp[comp.group == 2]
    assert (g2["rating_raw"] == 4 - g2["rating"]).all()
    g1 = comp[comp.group == 1]
    assert (g1["rating_raw"] == g1["rating"]).all()


def test_errors() -> None:
    with pytest.raises(AnalysisError, match="n_participants must be at least 4, got 3"):
        simulate_responses(3)
    with pytest.raises(AnalysisError, match="noise_sd must be >= 0"):
        simulate_responses(10, noise_sd=-1)
