"""Effect sizes with confidence intervals.

``d_z`` (standardised mean of paired differences) with a CI by inverting the noncentral t
distribution, and partial eta squared with a CI by inverting the noncentral F distribution
(Steiger 2004, *Psychological Methods* 9:164; the usual 90% interval that matches a
``p < .05`` F test).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt
from scipy import optimize, stats

from analysis.errors import AnalysisError

__all__ = [
    "PairedEffect",
    "noncentrality_ci",
    "paired_effect",
    "partial_eta_squared_ci",
]


@dataclass(frozen=True, slots=True)
class PairedEffect:
    """Effect of a paired difference ``d = after - before`` (rating points).

    Attributes
    ----------
    n : participants; mean_diff, sd_diff : mean and SD of d (rating points);
    ci_low, ci_high : t-based CI of the mean difference; d_z : mean_diff / sd_diff;
    d_z_low, d_z_high : noncentral-t CI of d_z; level : confidence level.
    """

    n: int
    mean_diff: float
    sd_diff: float
    ci_low: float
    ci_high: float
    d_z: float
    d_z_low: float
    d_z_high: float
    level: float

    def to_dict(self) -> dict[str, float]:
        """All fields as a plain dict."""
        return {k: float(v) for k, v in asdict(self).items()}


def _solve_decreasing(fun: Callable[[float], float], target: float, start: float) -> float:
    """Solve ``fun(x) = target`` for a function decreasing in x, searching upward from start."""
    lo, hi = start, max(start + 1.0, 1.0)
    while fun(hi) > target:
        lo, hi = hi, hi * 2.0
        if hi > 1e7:
            return np.inf
    return float(optimize.brentq(lambda x: fun(x) - target, lo, hi, xtol=1e-12, rtol=1e-12))


def noncentrality_ci(
    f_value: float, df1: float, df2: float, level: float = 0.90
) -> tuple[float, float]:
    """CI for the noncentrality parameter λ of an observed ``F(df1, df2)`` statistic.

    Returns ``(λ_low, λ_high)`` with ``P(F <= f | λ_low) = (1+level)/2`` and
    ``P(F <= f | λ_high) = (1-level)/2``; bounds are 0 where the equation has no positive root.
    """
    if not 0 < level < 1:
        raise AnalysisError(f"level must be in (0, 1), got {level}")
    if not np.isfinite(f_value) or f_value < 0:
        return (np.nan, np.nan)
    upper_tail = (1 + level) / 2
    lower_tail = (1 - level) / 2

    def cdf(lam: float) -> float:
        if lam <= 0:
            return float(stats.f.cdf(f_value, df1, df2))
        return float(stats.ncf.cdf(f_value, df1, df2, lam))

    c0 = cdf(0.0)
    lo = 0.0 if c0 <= upper_tail else _solve_decreasing(cdf, upper_tail, 0.0)
    hi = 0.0 if c0 <= lower_tail else _solve_decreasing(cdf, lower_tail, 0.0)
    return (lo, hi)


def partial_eta_squared_ci(
    f_value: float, df1: float, df2: float, level: float = 0.90
) -> tuple[float, float]:
    """CI for partial η² from an F test, by noncentral-F inversion.

    Parameters
    ----------
    f_value, df1, df2 : float
        The observed F and its degrees of freedom.
    level : float
        Confidence level (0.90 by default, the interval matching a 5% F test).

    Returns
    -------
    (low, high) : tuple of float
        ``λ / (λ + df1 + df2 + 1)`` at the λ bounds (Steiger 2004, eq. 8; exact for fixed-effect
        between designs, an approximation for within-subject strata).

    Examples
    --------
    >>> lo, hi = partial_eta_squared_ci(6.39, 1, 48)
    >>> 0 < lo < 6.39 / (6.39 + 48) < hi < 1
    True
    """
    lam_lo, lam_hi = noncentrality_ci(f_value, df1, df2, level)
    n = df1 + df2 + 1
    return (lam_lo / (lam_lo + n), lam_hi / (lam_hi + n))


def paired_effect(after: npt.ArrayLike, before: npt.ArrayLike, level: float = 0.95) -> PairedEffect:
    """Raw mean difference and d_z of paired scores, with CIs.

    Parameters
    ----------
    after, before : array_like, shape (n,)
        Paired scores (e.g. optimized and original ratings of the same participants).
    level : float
        Confidence level for both intervals.

    Returns
    -------
    PairedEffect

    Raises
    ------
    AnalysisError
        Different lengths, fewer than 2 pairs, or non-finite values.
    """
    a = np.asarray(after, dtype=np.float64)
    b = np.asarray(before, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise AnalysisError(
            f"after and before must be 1-D of equal length, got {a.shape} and {b.shape}"
        )
    if a.size < 2:
        raise AnalysisError(f"need at least 2 pairs, got {a.size}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise AnalysisError("paired scores contain missing or non-finite values")
    d = a - b
    n = d.size
    mean = float(d.mean())
    sd = float(d.std(ddof=1))
    tcrit = float(stats.t.ppf((1 + level) / 2, n - 1))
    se = sd / np.sqrt(n)
    if sd == 0:
        return PairedEffect(n, mean, sd, mean, mean, np.nan, np.nan, np.nan, level)
    dz = mean / sd
    t_obs = dz * np.sqrt(n)
    df = n - 1

    def cdf(nc: float) -> float:
        value = float(stats.nct.cdf(t_obs, df, nc))
        if np.isnan(value):  # far tails, where scipy's series can fail
            return 0.0 if nc > t_obs else 1.0
        return value

    upper_tail, lower_tail = (1 + level) / 2, (1 - level) / 2
    width = 8.0 * (1.0 + abs(t_obs) / np.sqrt(2.0 * df)) + 2.0
    a, b = t_obs - width, t_obs + width
    nc_lo = float(optimize.brentq(lambda nc: cdf(nc) - upper_tail, a, b, xtol=1e-12))
    nc_hi = float(optimize.brentq(lambda nc: cdf(nc) - lower_tail, a, b, xtol=1e-12))
    return PairedEffect(
        n=n,
        mean_diff=mean,
        sd_diff=sd,
        ci_low=float(mean - tcrit * se),
        ci_high=float(mean + tcrit * se),
        d_z=dz,
        d_z_low=float(nc_lo / np.sqrt(n)),
        d_z_high=float(nc_hi / np.sqrt(n)),
        level=level,
    )
