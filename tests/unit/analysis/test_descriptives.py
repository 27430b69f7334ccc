"""analysis.descriptives against direct pandas/scipy computations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from analysis.descriptives import comparison_table, descriptives, item_wide
from analysis.errors import AnalysisError
from analysis.schema import validate_responses


@pytest.fixture
def valid(responses: pd.DataFrame) -> pd.DataFrame:
    return validate_responses(responses)


def test_rating_cells_and_marginals(valid: pd.DataFrame) -> None:
    table = descriptives(valid).ratings.set_index(["item_id", "cost_function", "order"])
    sel = valid[(valid.item_id == "realistic") & (valid.cost_function == "optimized")]
    cell = sel[sel.order == "optimized_first"]["rating"]
    row = table.loc[("realistic", "optimized", "optimized_first")]
    assert row["n"] == len(cell) == 13
    assert_allclose(
        row[["mean", "sd", "median"]].to_numpy(dtype=float),
        [cell.mean(), cell.std(ddof=1), cell.median()],
        rtol=1e-12,
        atol=0,
    )
    q1, q3 = np.quantile(cell, [0.25, 0.75])
    assert_allclose(row["iqr"], q3 - q1, rtol=0, atol=1e-12)
    marg = table.loc[("realistic", "optimized", "all")]
    assert marg["n"] == 26
    assert_allclose(marg["mean"], sel["rating"].mean(), rtol=1e-12, atol=0)
    by_order = table.loc[("realistic", "all", "original_first")]
    assert by_order["n"] == 26


def test_distribution_counts(valid: pd.DataFrame) -> None:
    dist = descriptives(valid).distribution
    counts = dist[[f"r{k}" for k in range(5)]].sum(axis=1)
    assert (counts == dist["n"]).all()
    assert dist["n"].sum() == len(valid)
    looks = dist[dist.item_id == "looks_better"].iloc[0]
    direct = (valid.loc[valid.item_id == "looks_better", "rating"] == 3).sum()
    assert looks["r3"] == direct


def test_comparison_one_sample_t(valid: pd.DataFrame) -> None:
    comp = comparison_table(valid).set_index("item_id")
    v = valid.loc[valid.item_id == "more_natural", "rating"].astype(float)
    ref = stats.ttest_1samp(v, 2.0)
    ci = ref.confidence_interval(0.95)
    row = comp.loc["more_natural"]
    assert_allclose([row["t"], row["p"]], [ref.statistic, ref.pvalue], rtol=1e-10, atol=0)
    assert_allclose([row["ci_low"], row["ci_high"]], [ci.low, ci.high], rtol=1e-10, atol=0)
    assert_allclose(row["sd"], v.std(ddof=1), rtol=1e-12, atol=0)


def test_item_wide(valid: pd.DataFrame) -> None:
    wide = item_wide(valid, "quality")
    assert len(wide) == 26
    assert_allclose(wide["d"], wide["optimized"] - wide["original"], rtol=0, atol=0)


def test_unknown_item(valid: pd.DataFrame) -> None:
    with pytest.raises(AnalysisError, match="item 'speed' is not a rating item"):
        item_wide(valid, "speed")


def test_summary_and_html(valid: pd.DataFrame) -> None:
    d = descriptives(valid)
    assert "Participants per order group: original_first: 13" in str(d)
    assert d.to_html().count("<table") == 3
