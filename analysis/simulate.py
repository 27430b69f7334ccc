"""Seeded simulation of a study's ``responses`` table, in exactly the SPEC §6 format."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime, timedelta

import numpy as np
import pandas as pd

from analysis.errors import AnalysisError
from analysis.schema import COLUMNS, ORDER_OF_GROUP

__all__ = ["COMPARISON_ITEMS", "RATING_ITEMS", "simulate_responses"]

RATING_ITEMS: tuple[str, ...] = ("quality", "natural", "realistic", "noticeable")
"""Per-sequence items. For ``noticeable`` a higher rating is worse, so its effect is negated."""
COMPARISON_ITEMS: tuple[str, ...] = ("looks_better", "more_natural")


def _likert(latent: float) -> int:
    return int(np.clip(np.rint(latent), 0, 4))


def simulate_responses(
    n_participants: int = 26,
    *,
    effect: float = 0.5,
    order_effect: float = 0.0,
    interaction: float = 0.0,
    baseline: float = 2.0,
    subject_sd: float = 0.6,
    noise_sd: float = 0.7,
    comparison_mean: float = 2.7,
    rating_items: Sequence[str] = RATING_ITEMS,
    comparison_items: Sequence[str] = COMPARISON_ITEMS,
    continuous: bool = False,
    seed: int = 0,
    study_id: str = "sim",
) -> pd.DataFrame:
    """Simulate one study: participants alternately in order groups 1 and 2, 0..4 ratings.

    Latent model per participant ``s`` and rating item: ``baseline + u_s + effect·[optimized]
    + order_effect·[optimized_first] + interaction·[optimized]·[optimized_first] + e``, with
    ``u_s ~ N(0, subject_sd²)`` and ``e ~ N(0, noise_sd²)``, rounded and clipped to 0..4
    (``noticeable`` uses ``-effect``). Comparison items: ``comparison_mean + e`` rounded/clipped.

    Parameters
    ----------
    n_participants : int
        Total participants (>= 4); groups get ``ceil(n/2)`` and ``floor(n/2)``.
    effect, order_effect, interaction : float
        True effects in rating points (see the model above).
    baseline, subject_sd, noise_sd, comparison_mean : float
        Latent mean, between-participant SD, residual SD, comparison mean (rating points).
    rating_items, comparison_items : sequence of str
        Item ids to generate.
    continuous : bool
        Keep the latent (unrounded, unclipped) values in ``rating`` — not SPEC-valid, but useful
        for testing the algebra of the ANOVA on continuous data.
    seed : int
        Seed for ``numpy.random.default_rng``.
    study_id : str
        Value of the ``study_id`` column.

    Returns
    -------
    DataFrame
        The SPEC §6 columns, one row per answered item; ``position``/``cost_function``/
        ``stimulus_id`` are NaN on comparison rows (as read from a CSV).

    Examples
    --------
    >>> df = simulate_responses(4, seed=1)
    >>> sorted(df["order"].unique())
    ['optimized_first', 'original_first']
    """
    if n_participants < 4:
        raise AnalysisError(f"n_participants must be at least 4, got {n_participants}")
    for name, sd in (("subject_sd", subject_sd), ("noise_sd", noise_sd)):
        if sd < 0:
            raise AnalysisError(f"{name} must be >= 0, got {sd}")
    rng = np.random.default_rng(seed)
    start = datetime(2024, 1, 1, tzinfo=UTC)
    rows: list[dict[str, object]] = []
    for s in range(n_participants):
        group = 1 + s % 2
        order = ORDER_OF_GROUP[group]
        pid = f"p{s + 1:03d}"
        u = rng.normal(0.0, subject_sd)
        shown = ("original", "optimized") if group == 1 else ("optimized", "original")
        t = start + timedelta(minutes=10 * s)
        for position, cf in enumerate(shown, start=1):
            opt = 1.0 if cf == "optimized" else 0.0
            late = 1.0 if order == "optimized_first" else 0.0
            for item in rating_items:
                sign = -1.0 if item == "noticeable" else 1.0
                latent = (
                    baseline
                    + u
                    + sign * effect * opt
                    + order_effect * late
                    + interaction * opt * late
                    + rng.normal(0.0, noise_sd)
                )
                value: float | int = float(latent) if continuous else _likert(float(latent))
                t += timedelta(seconds=float(rng.uniform(2, 8)))
                rows.append(
                    {
                        "study_id": study_id,
                        "participant_id": pid,
                        "group": group,
                        "order": order,
                        "position": position,
                        "pair_id": "dance",
                        "session_position": position,
                        "stimulus_id": f"dance-{cf}",
                        "cost_function": cf,
                        "item_id": item,
                        "item_kind": "rating",
                        "rating": value,
                        "rating_raw": value,
                        "rt_ms": int(rng.integers(800, 6000)),
                        "answered_at": t.isoformat().replace("+00:00", "Z"),
                    }
                )
        for item in comparison_items:
            coded = _likert(comparison_mean + float(rng.normal(0.0, noise_sd)))
            raw = coded if group == 1 else 4 - coded
            t += timedelta(seconds=float(rng.uniform(2, 8)))
            rows.append(
                {
                    "study_id": study_id,
                    "participant_id": pid,
                    "group": group,
                    "order": order,
                    "position": np.nan,
                    "pair_id": "dance",
                    "session_position": np.nan,
                    "stimulus_id": np.nan,
                    "cost_function": np.nan,
                    "item_id": item,
                    "item_kind": "comparison",
                    "rating": coded,
                    "rating_raw": raw,
                    "rt_ms": int(rng.integers(800, 6000)),
                    "answered_at": t.isoformat().replace("+00:00", "Z"),
                }
            )
    return pd.DataFrame(rows, columns=list(COLUMNS))


def simulate_pair_study(
    n_participants: int = 60,
    *,
    n_pairs: int = 3,
    effect: float = 0.5,
    order_effect: float = 0.0,
    interaction: float = 0.0,
    pair_sd: float = 0.4,
    baseline: float = 2.0,
    subject_sd: float = 0.6,
    noise_sd: float = 0.7,
    rating_items: Sequence[str] = RATING_ITEMS,
    comparison_items: Sequence[str] = COMPARISON_ITEMS,
    continuous: bool = False,
    seed: int = 0,
    study_id: str = "sim-pairs",
) -> pd.DataFrame:
    """Simulate a study with several pairs: every participant rates both versions of each.

    Latent rating: ``baseline + u_s + v_p + effect·[optimized] + order_effect·[optimized_first]
    + interaction·[optimized]·[optimized_first] + e`` with participant intercepts
    ``u_s ~ N(0, subject_sd²)``, pair intercepts ``v_p ~ N(0, pair_sd²)``, ``e ~ N(0,
    noise_sd²)``, rounded and clipped to 0..4 unless ``continuous`` (``noticeable`` uses
    ``-effect``). Participant ``s`` is in group ``s mod (2 n_pairs) + 1``: odd groups see the
    original version first; the pair order is rotated by ``s // 2``.

    Returns
    -------
    DataFrame
        The SPEC §6 columns with ``pair_id`` ``pair1`` ... and ``session_position``.
    """
    if n_pairs < 2:
        raise AnalysisError(f"n_pairs must be at least 2, got {n_pairs}")
    if n_participants < 4:
        raise AnalysisError(f"n_participants must be at least 4, got {n_participants}")
    rng = np.random.default_rng(seed)
    start = datetime(2024, 1, 1, tzinfo=UTC)
    pairs = [f"pair{k + 1}" for k in range(n_pairs)]
    v = dict(zip(pairs, rng.normal(0.0, pair_sd, n_pairs), strict=True))
    rows: list[dict[str, object]] = []
    for s in range(n_participants):
        group = s % (2 * n_pairs) + 1
        order = ORDER_OF_GROUP[1 if group % 2 == 1 else 2]
        pid = f"p{s + 1:03d}"
        u = rng.normal(0.0, subject_sd)
        shown = ("original", "optimized") if group % 2 == 1 else ("optimized", "original")
        shift = (s // 2) % n_pairs
        t = start + timedelta(minutes=10 * s)
        for block, pair in enumerate(pairs[shift:] + pairs[:shift]):
            for position, cf in enumerate(shown, start=1):
                opt = 1.0 if cf == "optimized" else 0.0
                late = 1.0 if order == "optimized_first" else 0.0
                for item in rating_items:
                    sign = -1.0 if item == "noticeable" else 1.0
                    latent = (
                        baseline
                        + u
                        + v[pair]
                        + sign * effect * opt
                        + order_effect * late
                        + interaction * opt * late
                        + rng.normal(0.0, noise_sd)
                    )
                    value: float | int = float(latent) if continuous else _likert(float(latent))
                    t += timedelta(seconds=float(rng.uniform(2, 8)))
                    rows.append(
                        {
                            "study_id": study_id,
                            "participant_id": pid,
                            "group": group,
                            "order": order,
                            "position": position,
                            "pair_id": pair,
                            "session_position": 2 * block + position,
                            "stimulus_id": f"{pair}-{cf}",
                            "cost_function": cf,
                            "item_id": item,
                            "item_kind": "rating",
                            "rating": value,
                            "rating_raw": value,
                            "rt_ms": int(rng.integers(800, 6000)),
                            "answered_at": t.isoformat().replace("+00:00", "Z"),
                        }
                    )
            for item in comparison_items:
                coded = _likert(2.0 + effect + float(rng.normal(0.0, noise_sd)))
                raw = coded if order == "original_first" else 4 - coded
                t += timedelta(seconds=float(rng.uniform(2, 8)))
                rows.append(
                    {
                        "study_id": study_id,
                        "participant_id": pid,
                        "group": group,
                        "order": order,
                        "position": np.nan,
                        "pair_id": pair,
                        "session_position": np.nan,
                        "stimulus_id": np.nan,
                        "cost_function": np.nan,
                        "item_id": item,
                        "item_kind": "comparison",
                        "rating": coded,
                        "rating_raw": raw,
                        "rt_ms": int(rng.integers(800, 6000)),
                        "answered_at": t.isoformat().replace("+00:00", "Z"),
                    }
                )
    return pd.DataFrame(rows, columns=list(COLUMNS))
