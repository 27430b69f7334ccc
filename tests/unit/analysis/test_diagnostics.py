"""analysis.diagnostics."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
from numpy.testing import assert_allclose
from scipy import stats

from analysis.descriptives import item_wide
from analysis.diagnostics import diagnostics, qq_data, shapiro_wilk
from analysis.schema import validate_responses


def test_diagnostics_against_scipy(responses: pd.DataFrame) -> None:
    valid = validate_responses(responses)
    diag = diagnostics(valid, "realistic")
    wide = item_wide(valid, "realistic")
    resid = wide["d"] - wide.groupby("order")["d"].transform("mean")
    assert_allclose(np.sort(diag.within_residuals), np.sort(resid), rtol=0, atol=1e-12)
    sw = stats.shapiro(resid.to_numpy())
    row = diag.tests.iloc[0]
    assert row["test"].startswith("Shapiro-Wilk within")
    assert_allclose([row["statistic"], row["p"]], [sw.statistic, sw.pvalue], rtol=1e-12, atol=0)
    groups = [g["d"].to_numpy() for _, g in wide.groupby("order")]
    lev = stats.levene(*groups, center="median")
    row = diag.tests.iloc[3]
    assert_allclose(row["p"], lev.pvalue, rtol=1e-12, atol=0)
    fc = diag.floor_ceiling.set_index("cost_function")
    sel = valid[(valid.item_id == "realistic") & (valid.cost_function == "optimized")]
    assert fc.loc["optimized", "at_ceiling_4"] == (sel.rating == 4).sum()
    assert fc.loc["optimized", "at_floor_0"] == (sel.rating == 0).sum()
    assert len(diag.qq) == 26
    assert "Diagnostics for 'realistic'" in diag.summary()
    assert "<table" in diag.to_html()


def test_degenerate_inputs_give_nan_not_warnings() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(shapiro_wilk([1.0, 1.0, 1.0, 1.0]).p)
        assert np.isnan(shapiro_wilk([1.0, 2.0]).p)
        qq = qq_data([2.0, 2.0, 2.0])
    assert (qq["sample"] == 0).all()
