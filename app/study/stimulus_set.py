"""The demo study's stimulus set, built with the motion library's stimulus pipeline.

The study file names generated motions (``stimuli.synthetic_motion`` specs); this module turns
them into the four player clips of the flow with :func:`stimuli.stimulus_pairs.stimulus_pair`
(each weight set's globally optimal transition, 3 s + 3 s, no blending) and
:func:`stimuli.stimulus_pairs.instruction_examples` (an uncut walk, the highest-cost
transition), and records the library's manifest.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from app.study.study_file import MotionSpec, StudyConfig
from stimuli import OPTIMIZED, ORIGINAL, Motion, cost_matrix, player_clip, synthetic_motion
from stimuli.images import cost_matrix_image
from stimuli.search import Transition
from stimuli.stimulus_pairs import StimulusClip, instruction_examples, manifest, stimulus_pair

CLIP_NAMES: tuple[str, ...] = ("example_walk", "example_bad", "original", "optimized")


@dataclass(frozen=True, slots=True)
class StimulusSet:
    """Player clip JSON per clip name, what each clip shows, and the whole set's manifest.

    ``details`` and ``manifest`` hold the cut frames; they never reach participants.
    """

    clips: dict[str, dict[str, Any]]
    details: dict[str, dict[str, Any]]
    manifest: dict[str, Any] = field(default_factory=dict)
    images: dict[str, bytes] = field(default_factory=dict)
    """PNG per weight set: the pair's cost matrix with both chosen transitions marked."""


def _motion(spec: MotionSpec) -> Motion:
    return synthetic_motion(spec.kind, seed=spec.seed, duration_s=spec.duration_s, fps=spec.fps)


def _details(clip: StimulusClip, **extra: Any) -> dict[str, Any]:
    return {"i": clip.i, "j": clip.j, "cut_frame": clip.cut_frame, **dict(clip.costs), **extra}


def build_stimulus_set(config: StudyConfig, clip_ids: Mapping[str, str]) -> StimulusSet:
    """Generate the four clips of ``config`` (clip JSON ids taken from ``clip_ids``)."""
    pair = config.pair
    a = _motion(pair.motion)
    b = _motion(pair.second_motion) if pair.second_motion is not None else None
    sets = [
        type(w)(name=w.name, weights=w.weights, nu=pair.nu, provenance=w.provenance)
        for w in (ORIGINAL, OPTIMIZED)
    ]
    original, optimized = stimulus_pair(
        a, b, weight_sets=sets, context_s=pair.context_s, min_gap_s=pair.min_gap_s
    )
    walk, bad = instruction_examples(
        _motion(config.example_walk.motion),
        _motion(config.example_bad.motion),
        weights=sets[0],
        weight_sets=sets,
    )
    by_name = {
        "original": original,
        "optimized": optimized,
        "example_walk": walk,
        "example_bad": bad,
    }
    clips = {
        name: player_clip(clip.motion, clip_id=clip_ids[name]) for name, clip in by_name.items()
    }
    details = {
        "original": _details(original, pair_id=pair.id, cost_function="original"),
        "optimized": _details(optimized, pair_id=pair.id, cost_function="optimized"),
        "example_walk": _details(walk, kind="continuous"),
        "example_bad": _details(bad, kind="highest_cost"),
    }
    images: dict[str, bytes] = {}
    image_info: dict[str, Any] = {}
    marks = [Transition(c.i, c.j, c.costs[c.weights]) for c in (original, optimized)]
    for w in sets:
        png, lo, hi = cost_matrix_image(cost_matrix(a, b, weights=w), marks=marks)
        images[w.name] = png
        image_info[w.name] = {
            "file": f"cost-{w.name}.png",
            "min": lo,
            "max": hi,
            "marks": ["original (first colour)", "optimized (second colour)"],
        }
    data = manifest([original, optimized, walk, bad], sets)
    data["cost_matrix_images"] = image_info
    data.update(
        pair_id=pair.id,
        motion=pair.motion.model_dump(),
        second_motion=pair.second_motion.model_dump() if pair.second_motion else None,
        transitions_differ=(original.i, original.j) != (optimized.i, optimized.j),
    )
    return StimulusSet(clips=clips, details=details, manifest=data, images=images)
