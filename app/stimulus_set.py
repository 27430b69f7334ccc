"""The demo stimulus set, built with the motion library. The only module that uses
:mod:`stimuli`; it is imported inside the functions so the app works without it."""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from app.study_file import MotionSpec, StudyConfig

CLIP_NAMES: tuple[str, ...] = ("example_walk", "example_bad", "original", "optimized")


@dataclass(frozen=True, slots=True)
class StimulusSet:
    """Player clip JSON per clip name, what each clip shows, and the whole set's manifest.

    ``details`` and ``manifest`` hold the cut frames; they never reach participants.
    """

    clips: dict[str, dict[str, Any]]
    details: dict[str, dict[str, Any]]
    manifest: dict[str, Any] = field(default_factory=dict)


# Where each public name lives inside the library, for while ``stimuli/__init__`` does not
# re-export it yet (docs/interfaces.md fixes the top-level names; those win when present).
_HOMES: dict[str, str] = {
    "synthetic_motion": "stimuli.synthetic",
    "player_clip": "stimuli.player_data",
    "cost_matrix": "stimuli.cost",
    "ORIGINAL": "stimuli.weights",
    "OPTIMIZED": "stimuli.weights",
    "optimal_transition": "stimuli.search",
    "make_clip": "stimuli.clips",
}


class _Library:
    """The motion library, imported on first use (typed loosely: it may be incomplete)."""

    def __getattr__(self, name: str) -> Any:
        top = importlib.import_module("stimuli")
        if hasattr(top, name):
            return getattr(top, name)
        home = _HOMES.get(name, "stimuli")
        try:
            return getattr(importlib.import_module(home), name)
        except (ImportError, AttributeError) as exc:
            raise AttributeError(
                f"the motion library has no {name!r} yet (looked in {home})"
            ) from exc


def _stimuli() -> Any:
    return _Library()


def _motion(spec: MotionSpec) -> Any:
    stimuli = _stimuli()
    return stimuli.synthetic_motion(
        spec.kind, seed=spec.seed, duration_s=spec.duration_s, fps=spec.fps
    )


def _worst_transition(motion: Any, *, context_s: float, min_gap_s: float) -> tuple[int, int, float]:
    """The highest-cost admissible transition of ``motion`` with itself (the bad example)."""
    import numpy as np

    stimuli = _stimuli()
    cost = np.asarray(stimuli.cost_matrix(motion, weights=stimuli.ORIGINAL, nu=1.0))
    n = cost.shape[0]
    ctx = round(context_s * motion.fps)
    gap = round(min_gap_s * motion.fps)
    i_idx, j_idx = np.indices(cost.shape)
    ok = (i_idx >= ctx) & (j_idx <= n - 1 - ctx) & (np.abs(i_idx - j_idx) >= gap)
    if not ok.any():
        raise ValueError(
            f"example_bad motion has {n} frames; too short for {context_s} s of context"
        )
    masked = np.where(ok, cost, -np.inf)
    i, j = np.unravel_index(int(np.argmax(masked)), cost.shape)
    return int(i), int(j), float(cost[i, j])


def build_stimulus_set(config: StudyConfig, clip_ids: Mapping[str, str]) -> StimulusSet:
    """Generate the four clips of ``config`` (clip JSON ids taken from ``clip_ids``)."""
    stimuli = _stimuli()

    pair = config.pair
    a = _motion(pair.motion)
    b = _motion(pair.second_motion) if pair.second_motion is not None else None
    target = b if b is not None else a
    clips: dict[str, dict[str, Any]] = {}
    details: dict[str, dict[str, Any]] = {}
    transitions: dict[str, dict[str, Any]] = {}
    for cost_function, weights in (
        ("original", stimuli.ORIGINAL),
        ("optimized", stimuli.OPTIMIZED),
    ):
        t = stimuli.optimal_transition(
            a, b, weights=weights, nu=pair.nu, context_s=pair.context_s, min_gap_s=pair.min_gap_s
        )
        cut = {"i": int(t.i), "j": int(t.j), "cost": float(t.cost)}
        transitions[cost_function] = cut
        clip = stimuli.make_clip(a, int(t.i), target, int(t.j))
        clips[cost_function] = stimuli.player_clip(clip, clip_id=clip_ids[cost_function])
        details[cost_function] = {"pair_id": pair.id, "cost_function": cost_function, **cut}

    walk = _motion(config.example_walk.motion)
    i_walk = round(3.0 * walk.fps)
    walk_clip = stimuli.make_clip(walk, i_walk, walk, i_walk + 1)
    clips["example_walk"] = stimuli.player_clip(walk_clip, clip_id=clip_ids["example_walk"])
    details["example_walk"] = {"kind": "continuous", "i": i_walk, "j": i_walk + 1}

    bad = _motion(config.example_bad.motion)
    i_bad, j_bad, cost_bad = _worst_transition(bad, context_s=3.0, min_gap_s=1.0)
    bad_clip = stimuli.make_clip(bad, i_bad, bad, j_bad)
    clips["example_bad"] = stimuli.player_clip(bad_clip, clip_id=clip_ids["example_bad"])
    details["example_bad"] = {"kind": "highest_cost", "i": i_bad, "j": j_bad, "cost": cost_bad}

    manifest = {
        "pair_id": pair.id,
        "motion": pair.motion.model_dump(),
        "second_motion": pair.second_motion.model_dump() if pair.second_motion else None,
        "nu": pair.nu,
        "transitions": transitions,
        "transitions_differ": transitions["original"]["i"] != transitions["optimized"]["i"]
        or transitions["original"]["j"] != transitions["optimized"]["j"],
        "cut_at_s": 3.0,
        "generator": "stimuli.synthetic_motion + optimal_transition + make_clip",
    }
    return StimulusSet(clips=clips, details=details, manifest=manifest)
