"""analysis.effects: CIs checked against the distributions they invert and against scipy."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from analysis.effects import noncentrality_ci, paired_effect, partial_eta_squared_ci
from analysis.errors import AnalysisError


@pytest.mark.parametrize(("f_value", "df1", "df2"), [(6.39, 1, 48), (8.7, 1, 24), (4.0, 2, 116)])
def test_noncentral_f_bounds_solve_their_equations(f_value: float, df1: int, df2: int) -> None:
    lo, hi = noncentrality_ci(f_value, df1, df2, level=0.90)
    assert 0 < lo < hi
    assert_allclose(stats.ncf.cdf(f_value, df1, df2, lo), 0.95, rtol=0, atol=1e-8)
    assert_allclose(stats.ncf.cdf(f_value, df1, df2, hi), 0.05, rtol=0, atol=1e-8)
    e_lo, e_hi = partial_eta_squared_ci(f_value, df1, df2)
    n = df1 + df2 + 1
    assert_allclose([e_lo, e_hi], [lo / (lo + n), hi / (hi + n)], rtol=1e-12, atol=0)
    point = f_value * df1 / (f_value * df1 + df2)
    assert e_lo < point < e_hi


def test_small_f_gives_zero_lower_bound() -> None:
    # F(1, 48) = 1 has p = 0.32 > 0.10, so the 90% interval includes 0
    lo, hi = partial_eta_squared_ci(1.0, 1, 48)
    assert lo == 0.0
    assert hi > 0.0
    lo0, hi0 = partial_eta_squared_ci(0.001, 1, 48)
    assert lo0 == 0.0
    assert hi0 == 0.0  # even λ = 0 leaves P(F <= 0.001) < 0.05


def test_bad_level() -> None:
    with pytest.raises(AnalysisError, match=r"level must be in \(0, 1\), got 1.5"):
        partial_eta_squared_ci(3.0, 1, 10, level=1.5)


def test_paired_effect_matches_scipy() -> None:
    rng = np.random.default_rng(4)
    before = rng.normal(2.0, 1.0, 26)
    after = before + rng.normal(0.5, 0.8, 26)
    pe = paired_effect(after, before)
    ref = stats.ttest_rel(after, before)
    ci = ref.confidence_interval(0.95)
    assert_allclose([pe.ci_low, pe.ci_high], [ci.low, ci.high], rtol=1e-10, atol=0)
    assert_allclose(pe.d_z * np.sqrt(pe.n), ref.statistic, rtol=1e-10, atol=0)
    t_obs = ref.statistic
    assert_allclose(stats.nct.cdf(t_obs, 25, pe.d_z_low * np.sqrt(26)), 0.975, rtol=0, atol=1e-8)
    assert_allclose(stats.nct.cdf(t_obs, 25, pe.d_z_high * np.sqrt(26)), 0.025, rtol=0, atol=1e-8)
    assert pe.d_z_low < pe.d_z < pe.d_z_high


def test_paired_effect_zero_sd() -> None:
    pe = paired_effect([2.0, 3.0, 4.0], [1.0, 2.0, 3.0])
    assert pe.mean_diff == 1.0
    assert np.isnan(pe.d_z)


def test_paired_effect_errors() -> None:
    with pytest.raises(AnalysisError, match="equal length"):
        paired_effect([1.0, 2.0], [1.0])
    with pytest.raises(AnalysisError, match="at least 2 pairs"):
        paired_effect([1.0], [1.0])
    with pytest.raises(AnalysisError, match="non-finite"):
        paired_effect([1.0, np.nan], [1.0, 2.0])


@pytest.mark.parametrize("shift", [-3.0, 3.0])
def test_paired_effect_large_t(shift: float) -> None:
    """Large |t| (here about ±20) must not hit scipy's NaN tails of the noncentral t."""
    rng = np.random.default_rng(9)
    before = rng.normal(2.0, 1.0, 25)
    after = before + shift + rng.normal(0, 0.7, 25)
    pe = paired_effect(after, before)
    t_obs = pe.d_z * np.sqrt(25)
    assert_allclose(stats.nct.cdf(t_obs, 24, pe.d_z_low * 5), 0.975, rtol=0, atol=1e-8)
    assert_allclose(stats.nct.cdf(t_obs, 24, pe.d_z_high * 5), 0.025, rtol=0, atol=1e-8)
