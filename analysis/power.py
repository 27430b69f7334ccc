"""Power and sensitivity for the study's two analyses, two order groups of ``n`` each.

Every test is a 1-df F test, ``F ~ F(1, df2, λ)``, two-sided level ``alpha``.

Mixed design (the correct analysis; N = 2n participants, df2 = N - 2):

==============  ===================================================  ==========================
effect          standardised effect                                  λ
==============  ===================================================  ==========================
cost_function   ``d_z`` = mean(d) / SD(d), d = optimized - original  ``N · d_z²``
interaction     ``δ`` = (mean d₁ - mean d₂) / SD(d)                   ``n · δ² / 2``
order           ``d`` = (mean m₁ - mean m₂) / SD(m), m = participant  ``n · d² / 2``
                mean of the two ratings
==============  ===================================================  ==========================

Between design (the paper's analysis, each of the 2N ratings treated as independent; 4 cells of
n, df2 = 4n - 4): every effect as Cohen's ``f`` (``f = d / 2`` for a two-level main effect with
``d`` standardised by the within-cell SD), ``λ = f² · 4n``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Literal

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy import optimize, stats

from analysis.errors import AnalysisError

__all__ = [
    "EFFECTS",
    "detectable_effect",
    "power",
    "power_curve",
    "required_n",
    "sensitivity_table",
]

Design = Literal["mixed", "between"]
Effect = Literal["cost_function", "order", "interaction"]
EFFECTS: tuple[Effect, ...] = ("cost_function", "order", "interaction")
METRIC: dict[tuple[str, str], str] = {
    ("mixed", "cost_function"): "d_z",
    ("mixed", "interaction"): "delta (d of d between orders)",
    ("mixed", "order"): "d (participant means)",
    ("between", "cost_function"): "f",
    ("between", "interaction"): "f",
    ("between", "order"): "f",
}


def _check(design: str, effect: str, n_per_group: float, alpha: float) -> None:
    if design not in ("mixed", "between"):
        raise AnalysisError(f"design must be 'mixed' or 'between', got {design!r}")
    if effect not in EFFECTS:
        raise AnalysisError(f"effect must be one of {list(EFFECTS)}, got {effect!r}")
    if n_per_group < 2:
        raise AnalysisError(f"n_per_group must be at least 2, got {n_per_group}")
    if not 0 < alpha < 1:
        raise AnalysisError(f"alpha must be in (0, 1), got {alpha}")


def _lambda_df(design: str, effect: str, n: float, es: float) -> tuple[float, float]:
    if design == "between":
        return es * es * 4 * n, 4 * n - 4
    total = 2 * n
    if effect == "cost_function":
        return total * es * es, total - 2
    return n * es * es / 2, total - 2


def power(
    effect_size: float,
    n_per_group: float,
    *,
    design: Design = "mixed",
    effect: Effect = "cost_function",
    alpha: float = 0.05,
) -> float:
    """Power of the two-sided test of one effect.

    Parameters
    ----------
    effect_size : float
        Standardised effect in the metric of the module table (d_z, δ, d or f).
    n_per_group : float
        Participants per order group.
    design : {"mixed", "between"}
    effect : {"cost_function", "order", "interaction"}
    alpha : float

    Returns
    -------
    float
        ``P(F > F_crit | λ)``.

    Examples
    --------
    >>> round(power(0.5, 64, effect="interaction"), 2)  # Cohen (1988) table 2.4.1: n = 64, d = .5
    0.8
    """
    _check(design, effect, n_per_group, alpha)
    lam, df2 = _lambda_df(design, effect, n_per_group, effect_size)
    fcrit = float(stats.f.isf(alpha, 1, df2))
    if lam == 0:
        return alpha
    return float(stats.ncf.sf(fcrit, 1, df2, lam))


def detectable_effect(
    n_per_group: float,
    *,
    design: Design = "mixed",
    effect: Effect = "cost_function",
    alpha: float = 0.05,
    target_power: float = 0.80,
) -> float:
    """Smallest standardised effect detected with ``target_power`` at this N (sensitivity)."""
    _check(design, effect, n_per_group, alpha)
    if not alpha < target_power < 1:
        raise AnalysisError(f"target_power must be in (alpha, 1), got {target_power}")
    hi = 1.0
    while power(hi, n_per_group, design=design, effect=effect, alpha=alpha) < target_power:
        hi *= 2
    return float(
        optimize.brentq(
            lambda es: (
                power(es, n_per_group, design=design, effect=effect, alpha=alpha) - target_power
            ),
            1e-9,
            hi,
            xtol=1e-12,
        )
    )


def required_n(
    effect_size: float,
    *,
    design: Design = "mixed",
    effect: Effect = "cost_function",
    alpha: float = 0.05,
    target_power: float = 0.80,
    max_n: int = 100_000,
) -> int:
    """Smallest participants-per-group n reaching ``target_power`` for ``effect_size``."""
    if effect_size <= 0:
        raise AnalysisError(f"effect_size must be > 0, got {effect_size}")
    _check(design, effect, 2, alpha)

    def pw(n: int) -> float:
        return power(effect_size, n, design=design, effect=effect, alpha=alpha)

    lo, hi = 2, 2
    while pw(hi) < target_power:
        lo, hi = hi, hi * 2
        if hi > max_n:
            raise AnalysisError(f"more than {max_n} per group needed for effect {effect_size}")
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if pw(mid) < target_power else (lo, mid)
    return lo if pw(lo) >= target_power else hi


def sensitivity_table(
    n_per_group: float, *, alpha: float = 0.05, target_power: float = 0.80
) -> pd.DataFrame:
    """Detectable effect per design × effect at this N.

    Returns
    -------
    DataFrame
        Columns ``design, effect, metric, n_per_group, df2, detectable_effect``.
    """
    rows = []
    for design in ("mixed", "between"):
        for effect in EFFECTS:
            es = detectable_effect(
                n_per_group, design=design, effect=effect, alpha=alpha, target_power=target_power
            )
            rows.append(
                {
                    "design": design,
                    "effect": effect,
                    "metric": METRIC[(design, effect)],
                    "n_per_group": n_per_group,
                    "df2": _lambda_df(design, effect, n_per_group, 0.0)[1],
                    "detectable_effect": es,
                }
            )
    return pd.DataFrame(rows)


def power_curve(
    n_per_group: float | Sequence[float] = 13,
    effect_sizes: Iterable[float] | npt.ArrayLike | None = None,
    *,
    alpha: float = 0.05,
) -> pd.DataFrame:
    """Power as a function of effect size (and N) for every design × effect.

    Parameters
    ----------
    n_per_group : float or sequence of float
        Participants per order group (default 13, the paper's 26 in two groups).
    effect_sizes : array_like, optional
        Standardised effects (default 0 to 1.5 in steps of 0.05).
    alpha : float

    Returns
    -------
    DataFrame
        Columns ``design, effect, metric, n_per_group, effect_size, power``.
    """
    ns = [float(n_per_group)] if np.isscalar(n_per_group) else [float(x) for x in n_per_group]  # type: ignore[arg-type, union-attr]
    es = np.linspace(0, 1.5, 31) if effect_sizes is None else np.asarray(effect_sizes, dtype=float)
    rows = []
    for n in ns:
        for design in ("mixed", "between"):
            for effect in EFFECTS:
                for e in es:
                    rows.append(
                        {
                            "design": design,
                            "effect": effect,
                            "metric": METRIC[(design, effect)],
                            "n_per_group": n,
                            "effect_size": float(e),
                            "power": power(float(e), n, design=design, effect=effect, alpha=alpha),
                        }
                    )
    return pd.DataFrame(rows)
