"""analysis.nonparametric: exact permutation against brute force, wrappers against scipy, ART."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from analysis.anova import anova
from analysis.errors import AnalysisError
from analysis.nonparametric import (
    align,
    art_anova,
    brunner_munzel,
    mann_whitney,
    sign_flip_test,
    wilcoxon_signed_rank,
)
from analysis.simulate import simulate_responses


def _brute(d: np.ndarray) -> float:
    signs = np.array(list(itertools.product((-1, 1), repeat=d.size)))
    t = np.abs(signs @ np.abs(d))
    return float(np.mean(t >= abs(d.sum()) - 1e-9))


def test_sign_flip_integer_dp_equals_brute_force() -> None:
    d = np.array([1, 2, -1, 0, 3, 1, 1, -2, 2, 1, 0, 4], dtype=float)
    res = sign_flip_test(d)
    assert res.method.startswith("exact (integer")
    assert_allclose(res.p, _brute(d), rtol=1e-12, atol=0)


def test_sign_flip_real_values_enumerated() -> None:
    d = np.array([0.3, -0.1, 0.7, 0.25, 1.1, -0.4, 0.05, 0.6])
    res = sign_flip_test(d)
    assert res.method == "exact (full enumeration)"
    assert_allclose(res.p, _brute(d), rtol=1e-12, atol=0)


def test_sign_flip_monte_carlo_close_to_exact() -> None:
    d_int = np.array([1, 2, -1, 0, 3, 1, 1, -2, 2, 1, 0, 4, 1, -1, 2, 0, 1, 1, -1, 2, 1, 3])
    exact = sign_flip_test(d_int).p
    mc2 = sign_flip_test(d_int * 0.5 + 1e-7, n_resamples=100_000, seed=2)
    assert mc2.method.startswith("Monte Carlo")
    assert abs(mc2.p - exact) < 0.01


def test_sign_flip_example() -> None:
    assert_allclose(sign_flip_test([1, 1, 1, 1, 1]).p, 2 / 32, rtol=1e-12, atol=0)


def test_sign_flip_errors() -> None:
    with pytest.raises(AnalysisError, match="at least one difference"):
        sign_flip_test([])
    with pytest.raises(AnalysisError, match="non-finite"):
        sign_flip_test([1.0, np.nan])


def test_wilcoxon_matches_scipy() -> None:
    d = np.array([1, 2, -1, 0, 3, 1, 1, -2, 2, 1, 0, 4], dtype=float)
    res = wilcoxon_signed_rank(d)
    ref = stats.wilcoxon(d[d != 0], method="approx")
    assert_allclose(res.p, ref.pvalue, rtol=1e-12, atol=0)
    assert -1 <= res.effect <= 1
    assert "2 zero" in res.note
    assert np.isnan(wilcoxon_signed_rank([0, 0, 0]).p)


def test_mann_whitney_and_brunner_munzel_match_scipy() -> None:
    x = np.array([1, 2, 0, 1, 3, 1, 2], dtype=float)
    y = np.array([0, -1, 1, 0, 0, -2, 1, 0], dtype=float)
    mw = mann_whitney(x, y)
    assert_allclose(mw.p, stats.mannwhitneyu(x, y).pvalue, rtol=1e-12, atol=0)
    bm = brunner_munzel(x, y)
    assert_allclose(bm.p, stats.brunnermunzel(x, y).pvalue, rtol=1e-12, atol=0)
    # relative effect P(X<Y)+P(X=Y)/2 is 1 - the Mann-Whitney common-language effect
    assert_allclose(bm.effect, 1 - mw.effect, rtol=1e-12, atol=0)


def test_brunner_munzel_degenerate_is_nan_without_warning() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = brunner_munzel([1.0, 1.0, 1.0], [3.0, 3.0, 3.0])
    assert np.isnan(res.p)
    assert res.note


def test_two_sample_errors() -> None:
    with pytest.raises(AnalysisError, match="at least 2 values"):
        brunner_munzel([1.0], [1.0, 2.0])
    with pytest.raises(AnalysisError, match="both samples need values"):
        mann_whitney([], [1.0])


def _long(seed: int) -> pd.DataFrame:
    df = simulate_responses(
        26, effect=0.5, order_effect=0.4, interaction=0.3, seed=seed, continuous=True
    )
    out = df[(df.item_kind == "rating") & (df.item_id == "natural")].copy()
    out["rating"] = out["rating"].astype(float)
    return out


@pytest.mark.parametrize("term", [("order",), ("cost_function",), ("order", "cost_function")])
def test_alignment_keeps_only_its_effect(term: tuple[str, ...]) -> None:
    """ART correctness check (Wobbrock et al. 2011): before ranking, the aligned response
    carries the effect of interest unchanged and none of the other effects."""
    long = _long(7)
    factors = ["order", "cost_function"]
    orig = anova(
        long, "rating", between="order", within="cost_function", subject="participant_id"
    ).set_index("source")
    work = long.assign(aligned=align(long, "rating", factors, term))
    t = anova(
        work, "aligned", between="order", within="cost_function", subject="participant_id"
    ).set_index("source")
    name = ":".join(term)
    assert_allclose(t.loc[name, "ss"], orig.loc[name, "ss"], rtol=1e-10, atol=0)
    for other in ("order", "cost_function", "order:cost_function"):
        if other != name:
            assert_allclose(t.loc[other, "ss"], 0.0, rtol=0, atol=1e-10)


def test_art_anova_rows() -> None:
    long = _long(8)
    t = art_anova(long, "rating", between="order", within="cost_function", subject="participant_id")
    assert list(t["source"]) == ["order", "cost_function", "order:cost_function"]
    assert (t["analysis"] == "ART (secondary)").all()
    assert ((t["p"] >= 0) & (t["p"] <= 1)).all()


def test_art_anova_errors() -> None:
    with pytest.raises(AnalysisError, match="at least one factor"):
        art_anova(_long(1), "rating")
    with pytest.raises(AnalysisError, match=r"column\(s\) \['nope'\]"):
        art_anova(_long(1), "rating", between="nope")
