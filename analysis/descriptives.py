"""Table-2-style descriptive statistics of a validated responses table.

All statistics are in rating points (0..4 Likert). SDs use ``ddof=1``; quartiles use numpy's
default (linear) interpolation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from analysis.errors import AnalysisError
from analysis.schema import COST_FUNCTIONS, ORDERS

__all__ = [
    "Descriptives",
    "comparison_table",
    "descriptives",
    "distribution_table",
    "item_long",
    "item_wide",
    "rating_items",
    "rating_table",
]

LEVELS = tuple(range(5))
ALL = "all"


def rating_items(responses: pd.DataFrame) -> list[str]:
    """Rating (per-sequence) item ids, in order of first appearance."""
    return list(pd.unique(responses.loc[responses.item_kind == "rating", "item_id"]))


def comparison_items(responses: pd.DataFrame) -> list[str]:
    """Comparison item ids, in order of first appearance."""
    return list(pd.unique(responses.loc[responses.item_kind == "comparison", "item_id"]))


def item_long(responses: pd.DataFrame, item: str) -> pd.DataFrame:
    """Rows of one rating item with a float ``rating`` column.

    Raises
    ------
    AnalysisError
        If ``item`` is not a rating item of the table.
    """
    items = rating_items(responses)
    if item not in items:
        raise AnalysisError(f"item {item!r} is not a rating item of these responses; have {items}")
    out = responses[(responses.item_kind == "rating") & (responses.item_id == item)].copy()
    out["rating"] = out["rating"].astype(np.float64)
    return out


def item_wide(responses: pd.DataFrame, item: str) -> pd.DataFrame:
    """One row per participant: ``order, original, optimized, d`` (opt - orig) and ``mean``.

    Participants without both ratings are dropped.
    """
    long = item_long(responses, item)
    wide = long.pivot(index="participant_id", columns="cost_function", values="rating")
    wide = wide.reindex(columns=list(COST_FUNCTIONS)).dropna()
    wide.columns.name = None
    orders = long.groupby("participant_id")["order"].first()
    wide.insert(0, "order", orders.reindex(wide.index))
    wide["d"] = wide["optimized"] - wide["original"]
    wide["mean"] = (wide["optimized"] + wide["original"]) / 2
    return wide


def _summ(x: pd.Series) -> dict[str, float]:
    v = x.to_numpy(dtype=np.float64)
    n = v.size
    q1, med, q3 = np.quantile(v, [0.25, 0.5, 0.75]) if n else (np.nan,) * 3
    return {
        "n": float(n),
        "mean": float(v.mean()) if n else np.nan,
        "sd": float(v.std(ddof=1)) if n > 1 else np.nan,
        "median": float(med),
        "q1": float(q1),
        "q3": float(q3),
        "iqr": float(q3 - q1),
    }


def rating_table(responses: pd.DataFrame, items: Sequence[str] | None = None) -> pd.DataFrame:
    """n, mean, SD, median, quartiles, IQR per item × cost_function × order, plus marginals.

    Returns
    -------
    DataFrame
        Columns ``item_id, cost_function, order, n, mean, sd, median, q1, q3, iqr``; marginal
        rows have ``order == "all"`` (per cost function) or ``cost_function == "all"`` (per order).
    """
    rows: list[dict[str, object]] = []
    for item in items if items is not None else rating_items(responses):
        long = item_long(responses, item)
        for cf in COST_FUNCTIONS:
            for order in (*ORDERS, ALL):
                sel = long[(long.cost_function == cf) & ((long.order == order) | (order == ALL))]
                rows.append(
                    {"item_id": item, "cost_function": cf, "order": order, **_summ(sel["rating"])}
                )
        for order in ORDERS:
            sel = long[long.order == order]
            rows.append(
                {"item_id": item, "cost_function": ALL, "order": order, **_summ(sel["rating"])}
            )
    out = pd.DataFrame(rows)
    return out.astype({"n": np.int64}) if len(out) else out


def distribution_table(responses: pd.DataFrame) -> pd.DataFrame:
    """Counts of each response 0..4 per item (and cost function for rating items).

    Returns
    -------
    DataFrame
        Columns ``item_id, item_kind, cost_function, n, r0, r1, r2, r3, r4`` (``cost_function``
        is ``""`` for comparison items).
    """
    rows: list[dict[str, object]] = []
    keys = responses[["item_id", "item_kind", "cost_function"]].drop_duplicates()
    for _, key in keys.iterrows():
        sel = responses[
            (responses.item_id == key.item_id) & (responses.cost_function == key.cost_function)
        ]
        counts = sel["rating"].value_counts().reindex(list(LEVELS), fill_value=0)
        rows.append(
            {
                "item_id": key.item_id,
                "item_kind": key.item_kind,
                "cost_function": key.cost_function,
                "n": len(sel),
                **{f"r{k}": int(counts[k]) for k in LEVELS},
            }
        )
    return pd.DataFrame(rows)


def comparison_table(
    responses: pd.DataFrame, midpoint: float = 2.0, level: float = 0.95
) -> pd.DataFrame:
    """Table 2: comparison items' mean, SD, CI and a one-sample t test against the midpoint.

    Returns
    -------
    DataFrame
        Columns ``item_id, n, mean, sd, median, ci_low, ci_high, t, df, p`` (two-sided test of
        mean = ``midpoint``; 2 = "no difference" on the 0..4 scale).
    """
    rows: list[dict[str, object]] = []
    for item in comparison_items(responses):
        v = responses.loc[responses.item_id == item, "rating"].to_numpy(dtype=np.float64)
        n = v.size
        mean = float(v.mean())
        sd = float(v.std(ddof=1)) if n > 1 else np.nan
        se = sd / np.sqrt(n)
        tc = float(stats.t.ppf((1 + level) / 2, n - 1)) if n > 1 else np.nan
        if n > 1 and sd > 0:
            t = (mean - midpoint) / se
            p = float(2 * stats.t.sf(abs(t), n - 1))
        else:
            t, p = np.nan, np.nan
        rows.append(
            {
                "item_id": item,
                "n": n,
                "mean": mean,
                "sd": sd,
                "median": float(np.median(v)),
                "ci_low": mean - tc * se,
                "ci_high": mean + tc * se,
                "t": t,
                "df": float(n - 1),
                "p": p,
            }
        )
    cols = ["item_id", "n", "mean", "sd", "median", "ci_low", "ci_high", "t", "df", "p"]
    return pd.DataFrame(rows, columns=cols)


@dataclass(frozen=True, slots=True)
class Descriptives:
    """Descriptive tables of one study.

    Attributes
    ----------
    ratings : DataFrame
        :func:`rating_table` output.
    distribution : DataFrame
        :func:`distribution_table` output.
    comparisons : DataFrame
        :func:`comparison_table` output.
    n_participants : dict
        Participants per order group.
    """

    ratings: pd.DataFrame
    distribution: pd.DataFrame
    comparisons: pd.DataFrame
    n_participants: dict[str, int]

    def summary(self) -> str:
        """Plain-text tables."""
        groups = ", ".join(f"{k}: {v}" for k, v in self.n_participants.items())
        parts = [
            f"Participants per order group: {groups}",
            "Per-sequence ratings (0..4):",
            self.ratings.to_string(index=False, float_format=lambda x: f"{x:.2f}"),
            "Direct comparisons, optimized vs original (0..4, midpoint 2):",
            self.comparisons.to_string(index=False, float_format=lambda x: f"{x:.3g}"),
        ]
        return "\n".join(parts)

    def to_html(self) -> str:
        """HTML tables."""
        return (
            self.ratings.to_html(index=False, float_format=lambda x: f"{x:.2f}")
            + self.comparisons.to_html(index=False, float_format=lambda x: f"{x:.3g}")
            + self.distribution.to_html(index=False)
        )

    def __str__(self) -> str:
        return self.summary()


def descriptives(responses: pd.DataFrame, items: Sequence[str] | None = None) -> Descriptives:
    """All descriptive tables of a validated responses table.

    Parameters
    ----------
    responses : DataFrame
        Output of :func:`analysis.validate_responses`.
    items : sequence of str, optional
        Rating items to include (default: all).

    Returns
    -------
    Descriptives
    """
    per = responses.groupby("order")["participant_id"].nunique()
    return Descriptives(
        ratings=rating_table(responses, items),
        distribution=distribution_table(responses),
        comparisons=comparison_table(responses),
        n_participants={o: int(per.get(o, 0)) for o in ORDERS},
    )
