"""analysis.power against statsmodels, the noncentral t, and Cohen's (1988) tables."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from analysis.errors import AnalysisError
from analysis.power import detectable_effect, power, power_curve, required_n, sensitivity_table


@pytest.mark.parametrize("effect", ["interaction", "order"])
@pytest.mark.parametrize(("es", "n"), [(0.5, 13), (0.8, 20), (1.2, 9)])
def test_between_order_tests_match_statsmodels_two_sample_t(effect: str, es: float, n: int) -> None:
    from statsmodels.stats.power import TTestIndPower

    ref = TTestIndPower().power(effect_size=es, nobs1=n, ratio=1.0, alpha=0.05)
    ours = power(es, n, design="mixed", effect=effect)  # type: ignore[arg-type]
    assert_allclose(ours, ref, rtol=1e-8, atol=0)


@pytest.mark.parametrize(("dz", "n"), [(0.5, 13), (0.3, 40)])
def test_cost_effect_matches_noncentral_t(dz: float, n: int) -> None:
    total = 2 * n
    df = total - 2  # pooled within-order variance of d
    nc = dz * np.sqrt(total)
    tc = stats.t.isf(0.025, df)
    ref = stats.nct.sf(tc, df, nc) + stats.nct.cdf(-tc, df, nc)
    assert_allclose(power(dz, n, design="mixed", effect="cost_function"), ref, rtol=1e-8, atol=0)


def test_cohen_table() -> None:
    # Cohen (1988), Statistical Power Analysis, Table 2.4.1: d = .50, two-tailed a = .05,
    # power .80 needs n = 64 per group
    assert round(power(0.5, 64, effect="interaction"), 2) == 0.80
    assert required_n(0.5, effect="interaction") == 64


def test_detectable_effect_round_trip() -> None:
    for design in ("mixed", "between"):
        for effect in ("cost_function", "order", "interaction"):
            es = detectable_effect(13, design=design, effect=effect)  # type: ignore[arg-type]
            pw = power(es, 13, design=design, effect=effect)  # type: ignore[arg-type]
            assert_allclose(pw, 0.80, rtol=0, atol=1e-8)


def test_required_n_is_minimal() -> None:
    n = required_n(0.6, design="mixed", effect="cost_function")
    assert power(0.6, n, effect="cost_function") >= 0.8
    assert power(0.6, n - 1, effect="cost_function") < 0.8


def test_power_at_zero_is_alpha() -> None:
    assert_allclose(power(0.0, 13, alpha=0.05), 0.05, rtol=1e-12, atol=0)


def test_curve_and_table_shapes() -> None:
    curve = power_curve([10, 13], effect_sizes=[0.0, 0.5, 1.0])
    assert list(curve.columns) == [
        "design",
        "effect",
        "metric",
        "n_per_group",
        "effect_size",
        "power",
    ]
    assert len(curve) == 2 * 2 * 3 * 3
    for _, g in curve.groupby(["n_per_group", "design", "effect"]):
        assert np.all(np.diff(g["power"].to_numpy()) > 0)
    table = sensitivity_table(13)
    assert len(table) == 6
    mixed_cost = table[(table.design == "mixed") & (table.effect == "cost_function")]
    assert float(mixed_cost["df2"].iloc[0]) == 24


def test_power_errors() -> None:
    with pytest.raises(AnalysisError, match="design must be 'mixed' or 'between', got 'x'"):
        power(0.5, 13, design="x")  # type: ignore[arg-type]
    with pytest.raises(AnalysisError, match="effect must be one of"):
        power(0.5, 13, effect="age")  # type: ignore[arg-type]
    with pytest.raises(AnalysisError, match="n_per_group must be at least 2, got 1"):
        power(0.5, 1)
    with pytest.raises(AnalysisError, match="effect_size must be > 0"):
        required_n(0.0)
    with pytest.raises(AnalysisError, match="target_power must be in"):
        detectable_effect(13, target_power=0.01)
