"""Deterministic procedural motion: walks, runs, dances and gestures on a 17-joint humanoid.

The embedded default data of the project: the demo study and the tests need no motion files.
Every motion is an ordinary :class:`~stimuli.motion.Motion` on :data:`SYNTHETIC_SKELETON`
(Y-up, metres, facing +Z in the rest pose, left side at +X, arms hanging), whose joints are
the paper's 16 joints plus the root: ``Hips`` (pelvis, root, 6 BVH channels) and ``Spine``,
``Chest``, ``Neck``, ``Head``, ``LeftArm``/``RightArm`` (shoulder), ``LeftForeArm`` (elbow),
``LeftHand`` (wrist), ``LeftUpLeg`` (hip), ``LeftLeg`` (knee), ``LeftFoot`` (ankle), each with
3 rotation channels ``Zrotation Xrotation Yrotation``; end sites on the head top, the hands and
the toes. :func:`stimuli.roles.map_roles` maps all 17 joints, none is unmapped.

How the motion is made:

* **walk / run**: joint angles are periodic splines of the gait phase through normative
  sagittal-plane curves (hip flexion/extension, knee flexion with its stance bump and swing
  peak, ankle roll-over), pelvis rotation, obliquity and tilt, counter-rotating chest and
  opposing arm swing. The root is *derived from foot contact*: while a foot is in stance
  (heel first, then the ball) the root moves so that the contact point stays fixed on the
  floor, so the feet are planted by construction and the root advance matches the stride;
  runs have a flight phase (no contact) with a ballistic root. The hip amplitude is calibrated
  so that the mean speed is ``speed_mps``.
* **dance**: a seeded phrase of moves (step-touch, sway, arm raises, turns, knee lifts,
  twists), each one bar of four beats, repeated with seeded variation (amplitude, mirroring,
  an occasional substituted move), so the same moves recur and good transitions exist. The
  legs are solved by two-bone inverse kinematics onto planted or stepping feet.
* **gesture**: standing with a slow weight shift, breathing, and a seeded sequence of waves
  and points with either hand, separated by rest.

A seeded ``noise`` (smooth random modulation of cadence, amplitudes and posture) makes every
cycle a little different; ``noise=0`` gives an exactly periodic walk. The same arguments always
give bit-identical arrays.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from stimuli.errors import StimuliError
from stimuli.motion import Motion
from stimuli.synthetic.gait import _gait
from stimuli.synthetic.pose import _foot_points
from stimuli.synthetic.rig import (
    SYNTHETIC_JOINTS,
    SYNTHETIC_SKELETON,
    Kind,
    Proportions,
    standing_pelvis_height,
    synthetic_skeleton,
)
from stimuli.synthetic.standing import _dance, _gesture
from stimuli.synthetic.styles import RUN_STYLE, DanceStyle, GaitStyle, GestureStyle, _make_style

__all__ = [
    "RUN_STYLE",
    "SYNTHETIC_JOINTS",
    "SYNTHETIC_SKELETON",
    "DanceStyle",
    "GaitStyle",
    "GestureStyle",
    "Kind",
    "Proportions",
    "_foot_points",
    "standing_pelvis_height",
    "synthetic_motion",
    "synthetic_skeleton",
]


# -- the public generator ----------------------------------------------------------------------
def synthetic_motion(
    kind: Kind = "walk",
    *,
    seed: int = 0,
    duration_s: float = 10.0,
    fps: float = 30.0,
    **style: object,
) -> Motion:
    """A deterministic procedural motion on the synthetic humanoid.

    Parameters
    ----------
    kind
        ``"walk"``, ``"run"`` (a jog with a flight phase), ``"dance"`` or ``"gesture"``
        (standing, waving and pointing).
    seed
        Seed of the variation: the same arguments give bit-identical arrays, other seeds give
        a different but similar motion (start phase, heading, modulation, dance phrase).
    duration_s
        Length in seconds, at least two frames and at most 600 s.
    fps
        Frame rate, frames per second (1..1000).
    **style
        Fields of :class:`GaitStyle` (walk, run), :class:`DanceStyle` or
        :class:`GestureStyle`, e.g. ``speed_mps=1.1, arm_swing_deg=25, slouch_deg=20``.

    Returns
    -------
    Motion
        ``N = round(duration_s * fps)`` frames on ``synthetic_skeleton(height_m)``, Y-up,
        metres, named ``f"synthetic-{kind}-{seed}"``. Feet rest on the floor ``y = 0``.

    Raises
    ------
    StimuliError
        Unknown kind or style parameter, or a duration/rate out of range.

    Examples
    --------
    >>> m = synthetic_motion("walk", seed=1, duration_s=4.0)
    >>> m.n_frames, m.fps, len(m.unmapped_joints)
    (120, 30.0, 0)
    """
    params = _make_style(kind, style)
    if not (np.isfinite(fps) and 1.0 <= fps <= 1000.0):
        raise StimuliError(f"fps must be between 1 and 1000 frames per second, got {fps}")
    n = round(duration_s * fps) if np.isfinite(duration_s) else 0
    if n < 2 or duration_s > 600.0:
        raise StimuliError(
            f"duration_s must give at least 2 frames and be at most 600 s, got {duration_s} "
            f"at {fps} fps"
        )
    rng = np.random.default_rng([seed, sum(map(ord, kind))])
    if isinstance(params, GaitStyle):
        m = _gait(kind, params, rng, n, float(fps))
    elif isinstance(params, DanceStyle):
        m = _dance(params, rng, n, float(fps))
    else:
        m = _gesture(params, rng, n, float(fps))
    return replace(m, name=f"synthetic-{kind}-{seed}")
