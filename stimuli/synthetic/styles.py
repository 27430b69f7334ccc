"""Style parameters of the generated motion kinds (gait, dance, gesture) and their validation."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Literal

import numpy as np

from stimuli.errors import StimuliError


# -- styles ------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class GaitStyle:
    """Style of a walk or run (defaults: a 1.3 m/s walk; :func:`synthetic_motion` uses
    :data:`RUN_STYLE` for ``kind="run"``).

    Attributes
    ----------
    speed_mps
        Mean forward speed, m/s (the hip amplitude is calibrated to reach it).
    cadence_spm
        Steps per minute (two steps per gait cycle).
    arm_swing_deg
        Peak shoulder flexion/extension about the mean, degrees.
    elbow_deg
        Mean elbow flexion, degrees.
    bounce
        Scale of the stance knee flexion (1 = normal; more gives a springier gait).
    lean_deg
        Forward trunk lean, degrees.
    slouch_deg
        Extra chest flexion and head droop, degrees (a "sad" posture at 15-25).
    turn_dps
        Mean turning rate about the vertical, degrees per second (positive turns left).
    noise
        Scale of the seeded variation (0 = exactly periodic, 1 = default).
    height_m
        Figure height, metres.
    """

    speed_mps: float = 1.3
    cadence_spm: float = 110.0
    arm_swing_deg: float = 16.0
    elbow_deg: float = 12.0
    bounce: float = 1.0
    lean_deg: float = 3.0
    slouch_deg: float = 0.0
    turn_dps: float = 4.0
    noise: float = 1.0
    height_m: float = 1.75


RUN_STYLE = GaitStyle(
    speed_mps=3.0, cadence_spm=166.0, arm_swing_deg=22.0, elbow_deg=72.0, lean_deg=9.0
)
"""Default style of ``kind="run"`` (a 3 m/s jog)."""


@dataclass(frozen=True, slots=True)
class DanceStyle:
    """Style of a dance.

    Attributes
    ----------
    tempo_bpm
        Beats per minute; every move lasts one bar of four beats.
    energy
        Scale of the movement amplitudes (1 = default).
    phrase_moves
        Number of moves in the seeded phrase that the dance repeats (1..6).
    noise
        Scale of the seeded variation between repeats (0 = exact repeats).
    height_m
        Figure height, metres.
    """

    tempo_bpm: float = 112.0
    energy: float = 1.0
    phrase_moves: int = 4
    noise: float = 1.0
    height_m: float = 1.75


@dataclass(frozen=True, slots=True)
class GestureStyle:
    """Style of a standing gesture sequence.

    Attributes
    ----------
    hand
        ``"right"``, ``"left"`` or ``"both"``: which hand gestures (``"both"`` alternates).
    wave_hz
        Waving frequency, hertz.
    noise
        Scale of the seeded variation.
    height_m
        Figure height, metres.
    """

    hand: Literal["right", "left", "both"] = "right"
    wave_hz: float = 2.0
    noise: float = 1.0
    height_m: float = 1.75


Style = GaitStyle | DanceStyle | GestureStyle


def _make_style(kind: str, style: Mapping[str, object]) -> Style:
    base: Style
    if kind == "walk":
        base = GaitStyle()
    elif kind == "run":
        base = RUN_STYLE
    elif kind == "dance":
        base = DanceStyle()
    elif kind == "gesture":
        base = GestureStyle()
    else:
        raise StimuliError(f"kind must be one of 'walk', 'run', 'dance', 'gesture', got {kind!r}")
    names = {f.name for f in fields(base)}
    unknown = sorted(set(style) - names)
    if unknown:
        raise StimuliError(
            f"unknown style parameter(s) {unknown} for kind {kind!r}; known: {sorted(names)}"
        )
    try:
        out = replace(base, **style)  # type: ignore[arg-type]
    except TypeError as exc:
        raise StimuliError(f"bad style for kind {kind!r}: {exc}") from exc
    for f in fields(out):
        value = getattr(out, f.name)
        is_number = isinstance(value, float | int) and not isinstance(value, bool)
        if is_number and not np.isfinite(value):
            raise StimuliError(f"style parameter {f.name} must be finite, got {value}")
    return out
