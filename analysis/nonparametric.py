"""Rank and permutation analyses for ordinal (Likert) ratings.

* :func:`sign_flip_test` — exact permutation test of mean(d) = 0 (paired differences), by
  dynamic programming over integer sums when d is integer (Likert differences), by full
  enumeration for n <= 20 otherwise, else seeded Monte Carlo.
* :func:`wilcoxon_signed_rank`, :func:`mann_whitney`, :func:`brunner_munzel` — scipy's tests,
  wrapped so degenerate data give NaN with a note instead of warnings.
* :func:`art_anova` — aligned rank transform ANOVA (Wobbrock, Findlater, Gergle & Higgins,
  CHI 2011): for each effect, align (residual + estimated effect), rank, run the full ANOVA on
  the ranks, keep only that effect's row. A *secondary* analysis.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy import stats

from analysis.anova import anova
from analysis.errors import AnalysisError

__all__ = [
    "TestResult",
    "align",
    "art_anova",
    "brunner_munzel",
    "mann_whitney",
    "sign_flip_test",
    "wilcoxon_signed_rank",
]


@dataclass(frozen=True, slots=True)
class TestResult:
    """One hypothesis test.

    Attributes
    ----------
    test : name; statistic : test statistic; p : two-sided p-value (NaN if not computable);
    method : how p was obtained; effect : an effect size (see ``effect_name``); note : caveats.
    """

    test: str
    statistic: float
    p: float
    method: str
    effect: float = np.nan
    effect_name: str = ""
    note: str = ""

    def to_dict(self) -> dict[str, object]:
        """Fields as a plain dict."""
        return asdict(self)


def _vector(x: npt.ArrayLike, name: str) -> npt.NDArray[np.float64]:
    v = np.asarray(x, dtype=np.float64).ravel()
    if not np.isfinite(v).all():
        raise AnalysisError(f"{name} contains missing or non-finite values")
    return v


def sign_flip_test(d: npt.ArrayLike, *, n_resamples: int = 200_000, seed: int = 0) -> TestResult:
    """Permutation (sign-flip) test of mean(d) = 0, two-sided.

    Parameters
    ----------
    d : array_like, shape (n,)
        Paired differences (rating points).
    n_resamples : int
        Monte Carlo resamples, used only for non-integer d with n > 20.
    seed : int
        Seed for the Monte Carlo case.

    Returns
    -------
    TestResult
        ``statistic`` = mean(d); ``p`` = P(|Σ s_i |d_i|| >= |Σ d_i|) over random signs.

    Examples
    --------
    >>> round(sign_flip_test([1, 1, 1, 1, 1]).p, 4)  # 2 of 32 sign patterns are as extreme
    0.0625
    """
    v = _vector(d, "d")
    n = v.size
    if n == 0:
        raise AnalysisError("sign_flip_test needs at least one difference")
    obs = abs(float(v.sum()))
    a = np.abs(v)
    if np.allclose(a, np.rint(a), rtol=0, atol=1e-9):
        ai = np.rint(a).astype(np.int64)
        total = int(ai.sum())
        dist = np.zeros(2 * total + 1)
        dist[total] = 1.0
        for x in ai:
            if x == 0:
                continue
            new = np.zeros_like(dist)
            new[x:] += dist[:-x] * 0.5
            new[:-x] += dist[x:] * 0.5
            dist = new
        sums = np.arange(-total, total + 1)
        p = float(dist[np.abs(sums) >= round(obs) - 1e-9].sum())
        method = "exact (integer-sum enumeration of all 2^n sign patterns)"
    elif n <= 20:
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
        t = np.abs(signs @ a)
        p = float(np.mean(t >= obs - 1e-12 * max(obs, 1.0)))
        method = "exact (full enumeration)"
    else:
        rng = np.random.default_rng(seed)
        signs = rng.choice((-1.0, 1.0), size=(n_resamples, n))
        t = np.abs(signs @ a)
        p = float((1 + np.sum(t >= obs - 1e-12 * max(obs, 1.0))) / (1 + n_resamples))
        method = f"Monte Carlo ({n_resamples} resamples, seed {seed})"
    return TestResult("sign-flip permutation", float(v.mean()), min(p, 1.0), method)


def wilcoxon_signed_rank(d: npt.ArrayLike) -> TestResult:
    """Wilcoxon signed-rank test of d symmetric about 0 (zeros dropped, normal approximation
    with tie correction when there are ties or zeros).

    The effect is the matched-pairs rank-biserial correlation ``(W+ - W-) / (W+ + W-)``.
    """
    v = _vector(d, "d")
    nz = v[v != 0]
    if nz.size == 0:
        return TestResult("Wilcoxon signed-rank", np.nan, np.nan, "", note="all differences are 0")
    ranks = stats.rankdata(np.abs(nz))
    wp, wm = float(ranks[nz > 0].sum()), float(ranks[nz < 0].sum())
    method = "exact" if nz.size <= 50 and np.unique(np.abs(nz)).size == nz.size else "approx"
    res = stats.wilcoxon(nz, method=method)
    return TestResult(
        "Wilcoxon signed-rank",
        float(res.statistic),
        float(res.pvalue),
        f"scipy.stats.wilcoxon(method={method!r}) on the non-zero differences",
        effect=(wp - wm) / (wp + wm),
        effect_name="rank-biserial r",
        note=f"{v.size - nz.size} zero difference(s) dropped",
    )


def mann_whitney(x: npt.ArrayLike, y: npt.ArrayLike) -> TestResult:
    """Mann–Whitney U test (two-sided); effect = P(X > Y) + P(X = Y)/2 (common language)."""
    a, b = _vector(x, "x"), _vector(y, "y")
    if a.size == 0 or b.size == 0:
        raise AnalysisError(f"both samples need values, got sizes {a.size} and {b.size}")
    res = stats.mannwhitneyu(a, b, alternative="two-sided", method="auto")
    return TestResult(
        "Mann-Whitney U",
        float(res.statistic),
        float(res.pvalue),
        "scipy.stats.mannwhitneyu(method='auto')",
        effect=float(res.statistic) / (a.size * b.size),
        effect_name="P(X>Y)+P(X=Y)/2",
    )


def brunner_munzel(x: npt.ArrayLike, y: npt.ArrayLike) -> TestResult:
    """Brunner–Munzel test (two-sided, t approximation); robust to unequal variances.

    Degenerate data (no overlap or no variance in the placements) give NaN with a note.
    """
    a, b = _vector(x, "x"), _vector(y, "y")
    if a.size < 2 or b.size < 2:
        raise AnalysisError(f"both samples need at least 2 values, got {a.size} and {b.size}")
    with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
        warnings.simplefilter("always")
        res = stats.brunnermunzel(a, b, alternative="two-sided", distribution="t")
    stat, p = float(res.statistic), float(res.pvalue)
    note = "; ".join(str(w.message) for w in caught)
    if not (np.isfinite(stat) and np.isfinite(p)):
        stat, p = np.nan, np.nan
        note = note or "degenerate data (zero variance of placements)"
    # estimated P(X < Y) + P(X = Y)/2, Brunner & Munzel's relative effect
    rx = stats.rankdata(np.concatenate([a, b]))
    p_hat = (float(rx[a.size :].mean()) - (b.size + 1) / 2) / a.size
    return TestResult(
        "Brunner-Munzel",
        stat,
        p,
        "scipy.stats.brunnermunzel(distribution='t')",
        effect=p_hat,
        effect_name="P(X<Y)+P(X=Y)/2",
        note=note,
    )


def align(data: pd.DataFrame, dv: str, factors: Sequence[str], term: Sequence[str]) -> pd.Series:
    """Aligned response for one effect: ``y - cell mean + estimated effect of term``.

    The estimated effect is the inclusion–exclusion contrast of marginal means
    (``Σ_{S ⊆ term} (-1)^{|term|-|S|} mean_S``), as in ARTool.
    """
    y = data[dv].astype(np.float64)
    cell = y.groupby([data[f] for f in factors]).transform("mean")
    est = pd.Series(0.0, index=data.index)
    for size in range(len(term) + 1):
        for sub in itertools.combinations(term, size):
            sign = (-1.0) ** (len(term) - size)
            m = y.groupby([data[f] for f in sub]).transform("mean") if sub else y.mean()
            est = est + sign * m
    return (y - cell) + est


def art_anova(
    data: pd.DataFrame,
    dv: str,
    between: str | Sequence[str] | None = None,
    within: str | None = None,
    subject: str | None = None,
) -> pd.DataFrame:
    """Aligned rank transform ANOVA (secondary, for ordinal responses).

    Parameters
    ----------
    data, dv, between, within, subject
        As in :func:`analysis.anova` (Type III on the ranks).

    Returns
    -------
    DataFrame
        The :func:`analysis.anova` columns, one row per effect (each from its own aligned-rank
        ANOVA), plus ``analysis = "ART (secondary)"``.
    """
    b = [between] if isinstance(between, str) else list(between or [])
    factors = [*b, *([within] if within else [])]
    if not factors:
        raise AnalysisError("art_anova needs at least one factor")
    missing = [c for c in [dv, *factors] if c not in data.columns]
    if missing:
        raise AnalysisError(f"column(s) {missing} not in the data; available: {list(data.columns)}")
    terms = [t for k in range(1, len(factors) + 1) for t in itertools.combinations(factors, k)]
    rows = []
    for term in terms:
        work = data.copy()
        work["_art"] = stats.rankdata(align(data, dv, factors, term).to_numpy())
        table = anova(work, "_art", between=b or None, within=within, subject=subject)
        name = ":".join(term)
        rows.append(table[table["source"] == name])
    out = pd.concat(rows, ignore_index=True)
    out["analysis"] = "ART (secondary)"
    return out
