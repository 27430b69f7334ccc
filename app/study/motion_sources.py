"""Motions and weight sets a study file names, loaded from BVH files, generated, or built in.

Paths in a study file are relative to the study file's folder (``base_dir``). Each loaded
motion comes with a JSON-ready record of where it came from (file, SHA-256, the span kept),
which goes into the study's stimulus manifest and so into the export.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.study.study_file import (
    MAX_MOTION_FRAMES,
    BvhMotion,
    GeneratedMotion,
    MotionSpec,
    StimulusPair,
)
from stimuli import Motion, load_bvh, resample, synthetic_motion
from stimuli.activity import trim_idle
from stimuli.errors import StimuliError
from stimuli.stimulus_pairs import sha256_file
from stimuli.weights import BUILTIN, WeightSet


class StudySourceError(ValueError):
    """A file a study names is missing or unusable (the message names the field and file)."""


@dataclass(frozen=True, slots=True)
class LoadedMotion:
    """A motion ready for the stimulus pipeline, its file (``None``: generated), its record."""

    motion: Motion
    path: Path | None
    record: dict[str, Any]


def resolve(base_dir: Path, relative: str) -> Path:
    """``relative`` (a study-file path) resolved against the study file's folder."""
    return (base_dir / relative).resolve()


def _excerpt(motion: Motion, spec: BvhMotion, field: str) -> tuple[Motion, int, int]:
    start = round(spec.start_s * motion.fps)
    end = motion.n_frames if spec.end_s is None else round(spec.end_s * motion.fps)
    if start >= motion.n_frames or end > motion.n_frames:
        raise StudySourceError(
            f"{field}: {spec.file} is {motion.duration_s:.2f} s long; start_s {spec.start_s} / "
            f"end_s {spec.end_s} fall outside it"
        )
    return motion[start:end], start, end


def load_motion(spec: MotionSpec, *, base_dir: Path, fps: float, field: str) -> LoadedMotion:
    """The motion ``spec`` describes, at ``fps`` for BVH files (generated: its own ``fps``)."""
    if isinstance(spec, GeneratedMotion):
        motion = synthetic_motion(
            spec.kind, seed=spec.seed, duration_s=spec.duration_s, fps=spec.fps
        )
        made = {"generated": spec.model_dump(), "name": motion.name, "excerpt": motion.name}
        return LoadedMotion(motion, None, made)
    path = resolve(base_dir, spec.file)
    if not path.is_file():
        raise StudySourceError(f"{field}.file: {spec.file!r} not found (looked for {path})")
    try:
        raw = load_bvh(path, unit=spec.unit)
        cut, start, end = _excerpt(raw, spec, field)
        name = f"{path.stem}@{spec.start_s:g}-{cut.duration_s + spec.start_s:g}s"
        cut = type(cut)(
            cut.skeleton,
            cut.translations,
            cut.rotations,
            cut.fps,
            name=name,
            up_axis=cut.up_axis,
            unit_m=cut.unit_m,
            roles=cut.roles,
        )
        at_fps = cut if math.isclose(cut.fps, fps) else resample(cut, fps=fps)
        kept = trim_idle(at_fps) if spec.trim_idle else at_fps
    except StimuliError as exc:
        raise StudySourceError(f"{field}: {spec.file}: {exc}") from exc
    if kept.n_frames > MAX_MOTION_FRAMES:
        raise StudySourceError(
            f"{field}: {spec.file}: the excerpt has {kept.n_frames} frames at {fps:g} fps; at "
            f"most {MAX_MOTION_FRAMES} are allowed (its cost matrix grows with the square); "
            "cut it with start_s/end_s"
        )
    offset = 0
    if kept is not at_fps:
        offset = int(kept.name.rsplit("[", 1)[1].split(":", 1)[0])
    record: dict[str, Any] = {
        "name": kept.name,
        "excerpt": name,
        "file": spec.file,
        "resolved": str(path),
        "sha256": sha256_file(path),
        "file_fps": raw.fps,
        "file_frames": [start, end],
        "start_s": spec.start_s,
        "end_s": spec.end_s,
        "unit_m": raw.unit_m,
        "fps": kept.fps,
        "trim_idle": spec.trim_idle,
        "trimmed_frames": [offset, offset + kept.n_frames],
        "n_frames": kept.n_frames,
        "frames_note": (
            "frames i, j of the clips index this motion: the file's excerpt file_frames, "
            "resampled to fps, then trimmed_frames of that"
        ),
    }
    return LoadedMotion(kept, path, record)


def load_weights(
    spec: str, *, base_dir: Path, role: str, nu: float | None, field: str
) -> WeightSet:
    """Weight set ``spec`` (built-in name or file) renamed ``role``; provenance keeps its name."""
    if spec in BUILTIN:
        found = BUILTIN[spec]
        provenance: dict[str, Any] = {**found.provenance, "weights": spec}
    else:
        path = resolve(base_dir, spec)
        try:
            found = WeightSet.load(path)
        except StimuliError as exc:
            raise StudySourceError(f"{field}: {exc}") from exc
        provenance = {
            **found.provenance,
            "weights": found.name,
            "weights_file": spec,
            "weights_sha256": sha256_file(path),
        }
    return WeightSet(
        name=role,
        weights=found.weights,
        nu=found.nu if nu is None else nu,
        provenance=provenance,
    )


def pair_weight_sets(pair: StimulusPair, *, base_dir: Path, index: int) -> list[WeightSet]:
    """The pair's two weight sets, named ``original`` and ``optimized``."""
    return [
        load_weights(
            spec, base_dir=base_dir, role=role, nu=pair.nu, field=f"pairs.{index}.{role}_weights"
        )
        for role, spec in (
            ("original", pair.original_weights),
            ("optimized", pair.optimized_weights),
        )
    ]
