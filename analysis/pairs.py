"""Studies with several stimulus pairs: a linear mixed model and per-pair mixed ANOVAs.

With several pairs every participant rates both versions of every pair, so each rating item
has ``participants x pairs x 2`` ratings. :func:`mixed_model` fits, per item, the linear mixed
model

``rating ~ cost + order + cost:order + (1 | participant) + (1 | pair)``

with statsmodels ``MixedLM``: crossed random intercepts for participant and pair as two
variance components of one all-embracing group (REML). The fixed effects are coded ±1/2
(``cost``: optimized +1/2, original -1/2; ``order``: optimized_first +1/2, original_first
-1/2), so the ``cost`` coefficient is the optimized - original difference in rating points
averaged over the orders, ``order`` the optimized-first - original-first difference, and
``cost:order`` the difference of the cost differences between the orders. In a balanced
design these equal the cell-mean contrasts exactly. :func:`per_pair_anovas` runs the mixed
ANOVA (cost within, order between) of each pair on its own, with Holm's correction over the
pairs for each item and effect.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import pandas as pd
import statsmodels.formula.api as smf
from scipy import stats

from analysis.errors import AnalysisError
from analysis.multiplicity import holm

__all__ = ["FIXED_TERMS", "mixed_model", "pair_ids", "per_pair_anovas"]

FIXED_TERMS: dict[str, str] = {
    "Intercept": "grand mean (rating points)",
    "cost": "cost_function: optimized - original",
    "order": "order: optimized_first - original_first",
    "cost:order": "interaction: difference of the cost effect between the orders",
}
"""Fixed-effect terms of :func:`mixed_model` and what each coefficient is."""


def pair_ids(responses: pd.DataFrame) -> list[str]:
    """The pair ids of a validated responses table, in order of appearance."""
    return list(dict.fromkeys(str(p) for p in responses["pair_id"]))


def _long(responses: pd.DataFrame, item: str) -> pd.DataFrame:
    rows = responses[(responses.item_kind == "rating") & (responses.item_id == item)]
    if rows.empty:
        raise AnalysisError(f"no ratings of item {item!r}")
    return pd.DataFrame(
        {
            "rating": rows["rating"].astype(float).to_numpy(),
            "cost": np.where(rows["cost_function"] == "optimized", 0.5, -0.5),
            "order": np.where(rows["order"] == "optimized_first", 0.5, -0.5),
            "participant": rows["participant_id"].astype(str).to_numpy(),
            "pair": rows["pair_id"].astype(str).to_numpy(),
            "all": 1,
        }
    )


def _fit_one(item: str, long: pd.DataFrame) -> tuple[list[dict[str, object]], dict[str, object]]:
    model = smf.mixedlm(
        "rating ~ cost * order",
        long,
        groups="all",
        re_formula="0",
        vc_formula={"participant": "0 + C(participant)", "pair": "0 + C(pair)"},
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = model.fit(reml=True, method=["lbfgs", "powell"])
    names = list(fit.model.exog_names)
    z_crit = float(stats.norm.ppf(0.975))
    rows: list[dict[str, object]] = []
    for name in names:
        term = name
        est, se = float(fit.fe_params[name]), float(fit.bse_fe[name])
        z = est / se if se > 0 else np.nan
        rows.append(
            {
                "item_id": item,
                "term": term,
                "meaning": FIXED_TERMS.get(term, term),
                "estimate": est,
                "se": se,
                "z": z,
                "p": float(2 * stats.norm.sf(abs(z))) if np.isfinite(z) else np.nan,
                "ci_low": est - z_crit * se,
                "ci_high": est + z_crit * se,
            }
        )
    vc = dict(zip(fit.model.exog_vc.names, np.atleast_1d(fit.vcomp), strict=True))
    info: dict[str, object] = {
        "item_id": item,
        "var_participant": float(vc.get("participant", np.nan)),
        "var_pair": float(vc.get("pair", np.nan)),
        "var_residual": float(fit.scale),
        "n_observations": len(long),
        "n_participants": int(long["participant"].nunique()),
        "n_pairs": int(long["pair"].nunique()),
        "converged": bool(fit.converged),
        "warnings": "; ".join(sorted({str(w.message).splitlines()[0] for w in caught})),
    }
    return rows, info


def mixed_model(responses: pd.DataFrame, items: Sequence[str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The linear mixed model of each rating item (see the module docstring).

    Parameters
    ----------
    responses : DataFrame
        A validated responses table with several pairs.
    items : sequence of str
        Rating items.

    Returns
    -------
    (fixed, variance) : DataFrame, DataFrame
        ``fixed``: item_id, term, meaning, estimate, se, z, p, ci_low, ci_high (Wald, 95%,
        rating points); ``variance``: item_id, var_participant, var_pair, var_residual
        (rating points squared), n_observations, n_participants, n_pairs, converged, warnings.
    """
    fixed: list[dict[str, object]] = []
    variance: list[dict[str, object]] = []
    for item in items:
        long = _long(responses, item)
        if long["pair"].nunique() < 2:
            raise AnalysisError("the mixed model needs at least two pairs")
        rows, info = _fit_one(item, long)
        fixed += rows
        variance.append(info)
    return pd.DataFrame(fixed), pd.DataFrame(variance)


def per_pair_anovas(
    responses: pd.DataFrame, items: Sequence[str], *, ss_type: int = 3
) -> pd.DataFrame:
    """The mixed ANOVA of every pair and rating item, Holm-adjusted over the pairs.

    Returns
    -------
    DataFrame
        pair_id, item_id, source (order, cost_function, order:cost_function), F, df1, df2, p,
        np2, p_holm (Holm over the pairs, per item and source).
    """
    from analysis.study import mixed_anova  # the single-pair analysis, pair by pair

    rows: list[dict[str, object]] = []
    for pair in pair_ids(responses):
        subset = responses[responses["pair_id"] == pair]
        for item in items:
            result = mixed_anova(subset, item, ss_type=ss_type)
            for source in ("order", "cost_function", "order:cost_function"):
                r = result.effect(source)
                rows.append(
                    {
                        "pair_id": pair,
                        "item_id": item,
                        "source": source,
                        "F": float(r["F"]),
                        "df1": float(r["df1"]),
                        "df2": float(r["df2"]),
                        "p": float(r["p"]),
                        "np2": float(r["np2"]),
                    }
                )
    table = pd.DataFrame(rows)
    table["p_holm"] = np.nan
    for _, index in table.groupby(["item_id", "source"]).groups.items():
        table.loc[index, "p_holm"] = holm(table.loc[index, "p"].to_numpy())
    return table
