"""Assumption checks for the 2 × 2 mixed design of one rating item.

With two within levels the mixed ANOVA reduces to t tests on each participant's difference
``d = optimized - original`` (cost function, interaction) and mean (order), so normality is
checked on those, centred within order group: the *within residuals* ``d - mean_order(d)`` and
the *between residuals* ``mean - mean_order(mean)``. Homogeneity of variance across order
groups is checked with Levene's test (median-centred, i.e. Brown–Forsythe).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy import stats

from analysis.descriptives import item_long, item_wide
from analysis.display import display_table
from analysis.nonparametric import TestResult
from analysis.schema import ORDERS

__all__ = ["Diagnostics", "diagnostics", "qq_data", "shapiro_wilk"]


def shapiro_wilk(x: npt.ArrayLike, label: str = "") -> TestResult:
    """Shapiro–Wilk normality test; NaN with a note for n < 3 or zero range."""
    v = np.asarray(x, dtype=np.float64)
    name = f"Shapiro-Wilk {label}".strip()
    if v.size < 3:
        return TestResult(name, np.nan, np.nan, "scipy.stats.shapiro", note=f"n = {v.size} < 3")
    if np.ptp(v) == 0:
        return TestResult(name, np.nan, np.nan, "scipy.stats.shapiro", note="all values equal")
    res = stats.shapiro(v)
    return TestResult(name, float(res.statistic), float(res.pvalue), "scipy.stats.shapiro")


def _levene(groups: list[npt.NDArray[np.float64]], label: str) -> TestResult:
    name = f"Levene (median) {label}".strip()
    if any(g.size < 2 for g in groups):
        return TestResult(name, np.nan, np.nan, "scipy.stats.levene", note="a group has n < 2")
    with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
        warnings.simplefilter("always")
        res = stats.levene(*groups, center="median")
    stat, p = float(res.statistic), float(res.pvalue)
    note = "; ".join(str(w.message) for w in caught)
    if not np.isfinite(stat):
        stat, p, note = np.nan, np.nan, note or "zero spread in every group"
    return TestResult(name, stat, p, "scipy.stats.levene(center='median')", note=note)


def qq_data(x: npt.ArrayLike) -> pd.DataFrame:
    """Normal Q–Q coordinates: ``theoretical`` quantiles vs sorted standardised ``sample``."""
    v = np.sort(np.asarray(x, dtype=np.float64))
    sd = v.std(ddof=1) if v.size > 1 else 0.0
    z = (v - v.mean()) / sd if sd > 0 else np.zeros_like(v)
    (theo, _), _ = stats.probplot(v, dist="norm")
    return pd.DataFrame({"theoretical": np.asarray(theo, dtype=np.float64), "sample": z})


@dataclass(frozen=True, slots=True)
class Diagnostics:
    """Assumption checks of one rating item.

    Attributes
    ----------
    item : item id; tests : DataFrame of :class:`TestResult` rows; floor_ceiling : counts of
    ratings at 0 and 4 per cost function; qq : Q–Q data of the within residuals;
    within_residuals : d centred within order group (rating points).
    """

    item: str
    tests: pd.DataFrame
    floor_ceiling: pd.DataFrame
    qq: pd.DataFrame
    within_residuals: npt.NDArray[np.float64]

    def summary(self) -> str:
        """Plain-text tables."""
        return (
            f"Diagnostics for {self.item!r}\n"
            + display_table(self.tests, undefined=("statistic", "p")).to_string(index=False)
            + "\n"
            + self.floor_ceiling.to_string(index=False)
        )

    def to_html(self) -> str:
        """HTML tables."""
        tests = display_table(self.tests, undefined=("statistic", "p"))
        return tests.to_html(index=False) + display_table(self.floor_ceiling).to_html(index=False)

    def __str__(self) -> str:
        return self.summary()


def diagnostics(responses: pd.DataFrame, item: str) -> Diagnostics:
    """Normality, variance homogeneity and floor/ceiling checks for one rating item.

    Parameters
    ----------
    responses : DataFrame
        A validated responses table.
    item : str
        A rating item id.

    Returns
    -------
    Diagnostics
    """
    wide = item_wide(responses, item)
    long = item_long(responses, item)
    grp = wide.groupby("order")
    within = (wide["d"] - grp["d"].transform("mean")).to_numpy(dtype=np.float64)
    between = (wide["mean"] - grp["mean"].transform("mean")).to_numpy(dtype=np.float64)
    cell_resid = long["rating"] - long.groupby(["cost_function", "order"])["rating"].transform(
        "mean"
    )
    d_groups = [wide.loc[wide.order == o, "d"].to_numpy(dtype=np.float64) for o in ORDERS]
    m_groups = [wide.loc[wide.order == o, "mean"].to_numpy(dtype=np.float64) for o in ORDERS]
    cells = [
        g["rating"].to_numpy(dtype=np.float64) for _, g in long.groupby(["cost_function", "order"])
    ]
    results = [
        shapiro_wilk(within, "within residuals (d centred by order)"),
        shapiro_wilk(between, "between residuals (participant mean centred by order)"),
        shapiro_wilk(cell_resid.to_numpy(), "paper model residuals (rating - cell mean)"),
        _levene(d_groups, "d across order groups"),
        _levene(m_groups, "participant means across order groups"),
        _levene(cells, "ratings across the 4 cells (paper model)"),
    ]
    tests = pd.DataFrame([r.to_dict() for r in results])
    fc = []
    for cf, g in long.groupby("cost_function"):
        fc.append(
            {
                "cost_function": cf,
                "n": len(g),
                "at_floor_0": int((g["rating"] == 0).sum()),
                "at_ceiling_4": int((g["rating"] == 4).sum()),
            }
        )
    return Diagnostics(
        item=item,
        tests=tests,
        floor_ceiling=pd.DataFrame(fc),
        qq=qq_data(within),
        within_residuals=within,
    )
