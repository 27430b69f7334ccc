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

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from stimuli import quaternion as quat
from stimuli.errors import StimuliError
from stimuli.motion import Motion
from stimuli.skeleton import Skeleton

FloatArray = npt.NDArray[np.float64]
Kind = Literal["walk", "run", "dance", "gesture"]

_ROOT_CHANNELS = (
    "Xposition",
    "Yposition",
    "Zposition",
    "Zrotation",
    "Xrotation",
    "Yrotation",
)
_ROT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")
_GRAVITY = 9.81


# -- the skeleton ------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Proportions:
    """Segment lengths of the synthetic figure as fractions of its height (after Winter 2009).

    ``hip_height`` is the height of the hip joints standing; the pelvis joint sits
    ``pelvis_drop`` above them. ``foot_forward`` is ankle-to-toe-tip along the floor,
    ``heel_back`` ankle-to-heel.
    """

    ankle_height: float = 0.043
    shank: float = 0.246
    thigh: float = 0.245
    pelvis_drop: float = 0.030
    hip_width: float = 0.052
    spine: float = 0.060
    chest: float = 0.105
    neck: float = 0.125
    head: float = 0.055
    head_top: float = 0.091
    shoulder_height: float = 0.098
    shoulder_width: float = 0.106
    upper_arm: float = 0.186
    forearm: float = 0.146
    hand: float = 0.100
    foot_forward: float = 0.110
    heel_back: float = 0.035


SYNTHETIC_JOINTS: tuple[str, ...] = (
    "Hips",
    "Spine",
    "Chest",
    "Neck",
    "Head",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
)
_PARENTS = (-1, 0, 1, 2, 3, 2, 5, 6, 2, 8, 9, 0, 11, 12, 0, 14, 15)
_J = {name: k for k, name in enumerate(SYNTHETIC_JOINTS)}


def synthetic_skeleton(height_m: float = 1.75, proportions: Proportions | None = None) -> Skeleton:
    """The synthetic humanoid: 17 joints (pelvis root + the paper's 16), Y-up, metres.

    Rest pose: standing, arms hanging at the sides, facing +Z, left side at +X, every joint
    rotation the identity. The toe end sites touch the floor when the pelvis is at
    :func:`standing_pelvis_height`.

    Parameters
    ----------
    height_m
        Standing height (floor to head top), metres; must be in (0.5, 2.5).
    proportions
        Segment lengths as fractions of the height; default :class:`Proportions`.

    Returns
    -------
    Skeleton
        Joints in :data:`SYNTHETIC_JOINTS` order; the root has 6 channels
        (``Xposition Yposition Zposition Zrotation Xrotation Yrotation``), the others
        ``Zrotation Xrotation Yrotation``; end sites on Head, both hands and both feet.
    """
    if not (0.5 < height_m < 2.5):
        raise StimuliError(f"height_m must be between 0.5 and 2.5 metres, got {height_m}")
    p = proportions or Proportions()
    h = height_m
    hip_y = (p.ankle_height + p.shank + p.thigh) * h
    offsets = {
        "Hips": (0.0, hip_y + p.pelvis_drop * h, 0.0),
        "Spine": (0.0, p.spine * h, 0.0),
        "Chest": (0.0, p.chest * h, 0.0),
        "Neck": (0.0, p.neck * h, 0.0),
        "Head": (0.0, p.head * h, 0.0),
        "LeftArm": (p.shoulder_width * h, p.shoulder_height * h, 0.0),
        "LeftForeArm": (0.0, -p.upper_arm * h, 0.0),
        "LeftHand": (0.0, -p.forearm * h, 0.0),
        "LeftUpLeg": (p.hip_width * h, -p.pelvis_drop * h, 0.0),
        "LeftLeg": (0.0, -p.thigh * h, 0.0),
        "LeftFoot": (0.0, -p.shank * h, 0.0),
    }
    rows = []
    for name in SYNTHETIC_JOINTS:
        key = name.replace("Right", "Left")
        x, y, z = offsets[key]
        rows.append((-x if name.startswith("Right") else x, y, z))
    ah = p.ankle_height * h
    toe = (0.0, -ah, p.foot_forward * h)
    end_sites = (
        (_J["Head"], (0.0, p.head_top * h, 0.0)),
        (_J["LeftHand"], (0.0, -p.hand * h, 0.0)),
        (_J["RightHand"], (0.0, -p.hand * h, 0.0)),
        (_J["LeftFoot"], toe),
        (_J["RightFoot"], toe),
    )
    channels = tuple(_ROOT_CHANNELS if k == 0 else _ROT_CHANNELS for k in range(len(rows)))
    return Skeleton(
        names=SYNTHETIC_JOINTS,
        parents=_PARENTS,
        offsets=np.array(rows, dtype=np.float64),
        channels=channels,
        end_sites=end_sites,
    )


SYNTHETIC_SKELETON: Skeleton = synthetic_skeleton()
"""The default synthetic humanoid (1.75 m)."""


def standing_pelvis_height(skeleton: Skeleton = SYNTHETIC_SKELETON) -> float:
    """Height of the pelvis joint above the floor in the rest pose, metres."""
    legs = sum(skeleton.offsets[_J[k], 1] for k in ("LeftUpLeg", "LeftLeg", "LeftFoot"))
    foot = skeleton.end_sites[3][1][1]
    return float(-(legs + foot))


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


# -- small numeric helpers ---------------------------------------------------------------------
def _periodic(keys: list[tuple[float, float]]) -> Callable[[FloatArray], FloatArray]:
    """A periodic cubic spline through ``(phase, degrees)`` keys; returns radians."""
    x = np.array([k[0] for k in keys] + [keys[0][0] + 1.0])
    y = np.radians([k[1] for k in keys] + [keys[0][1]])
    spline = CubicSpline(x, y, bc_type="periodic")

    def evaluate(phase: FloatArray) -> FloatArray:
        out: FloatArray = spline(x[0] + np.mod(phase - x[0], 1.0))
        return out

    return evaluate


def _smooth_noise(rng: np.random.Generator, t: FloatArray, knot_s: float, n: int) -> FloatArray:
    """``(len(t), n)`` smooth standard-normal-ish noise, one random knot every ``knot_s``."""
    knots = np.arange(-knot_s, t[-1] + 2 * knot_s, knot_s)
    values = rng.standard_normal((knots.size, n))
    out: FloatArray = CubicSpline(knots, values)(t)
    return out


def _smoothstep(x: FloatArray) -> FloatArray:
    c = np.clip(x, 0.0, 1.0)
    out: FloatArray = c * c * (3.0 - 2.0 * c)
    return out


def _window(phase: FloatArray, start: float, end: float, ramp: float) -> FloatArray:
    """1 inside ``[start, end]`` of a periodic phase, smooth ramps of ``ramp`` inside the ends."""
    p = np.mod(phase - start, 1.0)
    length = end - start
    up = _smoothstep(p / ramp)
    down = _smoothstep((length - p) / ramp)
    out: FloatArray = np.where(p <= length, np.minimum(up, down), 0.0)
    return out


def _euler(z: FloatArray, x: FloatArray, y: FloatArray) -> FloatArray:
    """ZXY-intrinsic quaternions (N, 4) from angle arrays in radians (the BVH channel order)."""
    return quat.from_euler(np.stack(np.broadcast_arrays(z, x, y), axis=-1), "ZXY")


class _Pose:
    """Per-frame ZXY angles (radians) of every non-root joint, plus the root."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.angles = np.zeros((n, len(SYNTHETIC_JOINTS), 3))  # (z, x, y) per joint
        self.local: dict[int, FloatArray] = {}  # joints given directly as quaternions
        self.root_rot = quat.identity((n,))
        self.root_pos = np.zeros((n, 3))
        self.rows: slice | npt.NDArray[np.bool_] = slice(None)  # the frames set/add write

    def set(self, name: str, z: object = 0.0, x: object = 0.0, y: object = 0.0) -> None:
        k = _J[name]
        self.angles[self.rows, k, 0] = np.asarray(z, dtype=np.float64)
        self.angles[self.rows, k, 1] = np.asarray(x, dtype=np.float64)
        self.angles[self.rows, k, 2] = np.asarray(y, dtype=np.float64)

    def add(self, name: str, z: object = 0.0, x: object = 0.0, y: object = 0.0) -> None:
        k = _J[name]
        self.angles[self.rows, k, 0] += np.asarray(z, dtype=np.float64)
        self.angles[self.rows, k, 1] += np.asarray(x, dtype=np.float64)
        self.angles[self.rows, k, 2] += np.asarray(y, dtype=np.float64)

    def side(
        self, side: str, joint: str, z: object = 0.0, x: object = 0.0, y: object = 0.0
    ) -> None:
        """Set a sided joint with angles given for the LEFT side (mirrored for the right)."""
        s = 1.0 if side == "Left" else -1.0
        zz = s * np.asarray(z, dtype=np.float64)
        yy = s * np.asarray(y, dtype=np.float64)
        self.set(side + joint, zz, x, yy)

    def motion(self, skeleton: Skeleton, fps: float, name: str) -> Motion:
        rotations = _euler(self.angles[..., 0], self.angles[..., 1], self.angles[..., 2])
        rotations[:, 0] = self.root_rot
        for k, q in self.local.items():
            rotations[:, k] = q
        translations = np.broadcast_to(skeleton.offsets, (self.n, *skeleton.offsets.shape)).copy()
        translations[:, 0] = self.root_pos
        return Motion(
            skeleton=skeleton,
            translations=translations,
            rotations=quat.continuous(quat.normalize(rotations)),
            fps=fps,
            name=name,
        )


def _foot_points(motion: Motion, heel_back: float) -> FloatArray:
    """World heel and toe-tip points (N, 4, 3): L heel, L toe, R heel, R toe (floor level)."""
    pos, rot = motion.world_transforms()
    ah = -motion.skeleton.end_sites[3][1][1]
    fwd = motion.skeleton.end_sites[3][1][2]
    heel = np.array([0.0, -ah, -heel_back])
    ball = np.array([0.0, -ah, fwd])
    out = np.empty((motion.n_frames, 4, 3))
    for c, name in enumerate(("LeftFoot", "RightFoot")):
        k = _J[name]
        out[:, 2 * c] = pos[:, k] + quat.rotate(rot[:, k], heel)
        out[:, 2 * c + 1] = pos[:, k] + quat.rotate(rot[:, k], ball)
    return out


def _root_from_contact(points: FloatArray, weights: FloatArray, fps: float) -> FloatArray:
    """Root positions (N, 3) that keep the weighted contact points fixed on the floor.

    ``points`` are (N, P, 3) world offsets of the contact points from the root; ``weights``
    (N, P) >= 0. Frames with no contact (flight) move at a velocity interpolated between the
    neighbouring contact phases, vertically on a ballistic arc.
    """
    n = points.shape[0]
    total = weights.sum(axis=1)
    contact = total > 1e-6
    mid = 0.5 * (weights[1:] + weights[:-1])
    mid_total = mid.sum(axis=1)
    delta = points[1:] - points[:-1]
    step = np.full((n - 1, 2), np.nan)
    ok = mid_total > 1e-6
    for c, axis in enumerate((0, 2)):
        num = (mid * delta[..., axis]).sum(axis=1)
        step[ok, c] = -num[ok] / mid_total[ok]
    idx = np.arange(n - 1)
    for c in range(2):
        good = ~np.isnan(step[:, c])
        step[:, c] = np.interp(idx, idx[good], step[good, c])
    root = np.zeros((n, 3))
    root[1:, 0] = np.cumsum(step[:, 0])
    root[1:, 2] = np.cumsum(step[:, 1])
    height = np.full(n, np.nan)
    height[contact] = -(weights[contact] * points[contact][..., 1]).sum(axis=1) / total[contact]
    k = 0
    while k < n:
        if contact[k]:
            k += 1
            continue
        a = k - 1
        b = k
        while b < n and not contact[b]:
            b += 1
        if a < 0 or b >= n:  # flight at an end: hold the nearest contact height
            fill = height[b] if a < 0 else height[a]
            height[k:b] = fill
        else:
            frames = np.arange(k, b)
            s = (frames - a) / (b - a)
            arc = 0.5 * _GRAVITY * ((frames - a) / fps) * ((b - frames) / fps)
            height[k:b] = height[a] + (height[b] - height[a]) * s + arc
        k = b
    # nothing may go below the floor: the lowest point's requirement, as a smooth maximum
    need = -points[..., 1].min(axis=1)
    tau = 0.004
    root[:, 1] = height + tau * np.logaddexp(0.0, (need - height) / tau)
    return root


# -- walk and run ------------------------------------------------------------------------------
# Normative sagittal curves, phase 0 = heel strike of that leg (Winter 2009; Novacheck 1998 for
# running). Degrees: hip flexion +, knee flexion +, ankle dorsiflexion +.
_WALK: dict[str, list[tuple[float, float]]] = {
    "hip": [(0.0, 22), (0.1, 15), (0.3, 2), (0.5, -11), (0.6, -6), (0.73, 16), (0.85, 26)],
    "knee": [
        (0.0, 5),
        (0.12, 11),
        (0.25, 9.5),
        (0.4, 7),
        (0.52, 14),
        (0.62, 38),
        (0.72, 58),
        (0.82, 42),
        (0.93, 9),
    ],
    "ankle": [
        (0.0, 0),
        (0.07, -6),
        (0.25, 5),
        (0.45, 11),
        (0.55, 2),
        (0.63, -16),
        (0.75, -2),
        (0.88, 2),
    ],
    "toe_off": [(0.62, 0)],
}
_RUN: dict[str, list[tuple[float, float]]] = {
    "hip": [(0.0, 27), (0.15, 11), (0.33, -10), (0.45, -6), (0.6, 18), (0.78, 40), (0.92, 34)],
    "knee": [
        (0.0, 24),
        (0.15, 36),
        (0.33, 18),
        (0.45, 45),
        (0.6, 88),
        (0.72, 85),
        (0.85, 45),
        (0.95, 28),
    ],
    "ankle": [(0.0, 6), (0.12, 18), (0.3, -12), (0.38, -22), (0.5, -8), (0.7, 6), (0.88, 8)],
    "toe_off": [(0.38, 0)],
}


def _gait(kind: str, style: GaitStyle, rng: np.random.Generator, n: int, fps: float) -> Motion:
    skel = synthetic_skeleton(style.height_m)
    table = _WALK if kind == "walk" else _RUN
    run = kind == "run"
    toe_off = table["toe_off"][0][0]
    hip_curve, knee_curve, ankle_curve = (_periodic(table[k]) for k in ("hip", "knee", "ankle"))
    t = np.arange(n) / fps
    noise = style.noise
    # slow per-channel modulation: cadence, hip/knee/arm amplitude, posture, head, turn
    mod = noise * _smooth_noise(rng, t, 60.0 / style.cadence_spm * 2.0, 12)
    freq = style.cadence_spm / 120.0 * (1.0 + 0.025 * mod[:, 0])
    phase = rng.uniform(0.0, 1.0) + np.concatenate([[0.0], np.cumsum(freq[1:]) / fps])
    heading_rate = np.radians(style.turn_dps) * (1.0 + 0.6 * mod[:, 11])
    heading = (
        rng.uniform(-np.pi, np.pi) + np.concatenate([[0.0], np.cumsum(heading_rate[1:])]) / fps
    )
    tau = 2 * np.pi

    def build(hip_scale: float) -> Motion:
        pose = _Pose(n)
        for side, off in (("Left", 0.0), ("Right", 0.5)):
            ph = phase + off
            hip = hip_curve(ph)
            hip_mean = np.radians(8.0)
            hip = hip_mean + (hip - hip_mean) * hip_scale * (1.0 + 0.04 * mod[:, 1])
            knee = knee_curve(ph) * (1.0 + 0.05 * mod[:, 2])
            stance_bump = np.radians(12.0 if not run else 20.0) * _window(ph, 0.02, 0.3, 0.1)
            knee = knee + (style.bounce - 1.0) * stance_bump
            ankle = ankle_curve(ph)
            # stance-leg adduction shifts the pelvis over the stance foot
            stance = _window(ph, 0.0, toe_off, 0.15)
            add = np.radians(2.5) * stance - np.radians(1.5)
            pose.side(side, "UpLeg", z=-add, x=-hip, y=np.radians(-3.0))
            pose.side(side, "Leg", x=knee)
            pose.side(side, "Foot", z=np.radians(-1.0), x=-ankle, y=np.radians(4.0))
            # arms: opposite to the leg on the same side
            arm_phase = tau * (ph - 0.05)
            swing = np.radians(style.arm_swing_deg) * (1.0 + 0.08 * mod[:, 3])
            shoulder = np.radians(-4.0 if not run else 0.0) - swing * np.cos(arm_phase)
            elbow = np.radians(style.elbow_deg) + 0.3 * swing * (1.0 - np.cos(arm_phase))
            pose.side(side, "Arm", z=np.radians(6.0 if not run else 12.0), x=-shoulder)
            pose.side(side, "ForeArm", x=-elbow, y=np.radians(-20.0 if run else -8.0))
        cyc = tau * phase
        pelvis_yaw = -np.radians(5.0 if not run else 8.0) * np.cos(cyc)
        pelvis_roll = np.radians(4.0) * np.sin(cyc + tau * 0.15) * (0.5 if run else 1.0)
        pelvis_tilt = np.radians(style.lean_deg * 0.4 + 1.5 * np.cos(2 * cyc + 0.3))
        lean = np.radians(style.lean_deg) * 0.6 + np.radians(1.0) * mod[:, 4]
        slouch = np.radians(style.slouch_deg)
        pose.set("Spine", z=-0.5 * pelvis_roll, x=lean * 0.6, y=-0.5 * pelvis_yaw)
        pose.set("Chest", z=-0.3 * pelvis_roll, x=lean * 0.4 + 0.6 * slouch, y=-1.3 * pelvis_yaw)
        pose.set(
            "Neck",
            x=-0.5 * lean + 0.3 * slouch + np.radians(1.5) * mod[:, 5],
            y=np.radians(2.0) * mod[:, 6],
        )
        pose.set(
            "Head",
            z=np.radians(1.5) * mod[:, 7],
            x=-0.4 * lean + 0.4 * slouch + np.radians(1.5) * mod[:, 8],
            y=0.6 * pelvis_yaw + np.radians(3.0) * mod[:, 9],
        )
        yaw = quat.yaw_rotation(heading)
        pose.root_rot = quat.multiply(yaw, _euler(pelvis_roll, pelvis_tilt, pelvis_yaw))
        m = pose.motion(skel, fps, "")
        feet = _foot_points(m, Proportions().heel_back * style.height_m)
        rel = feet - m.root_world()[0][:, None, :]
        weights = np.empty((n, 4))
        for c, off in enumerate((0.0, 0.5)):
            ph = phase + off
            stance = _window(ph, 0.0, toe_off, 0.1 if not run else 0.03)
            roll = _smoothstep((np.mod(ph, 1.0) - 0.12) / (0.3 if not run else 0.12))
            weights[:, 2 * c] = stance * (1.0 - roll)
            weights[:, 2 * c + 1] = stance * roll
        pose.root_pos = _root_from_contact(rel, weights, fps)
        pose.root_pos[:, 0] -= pose.root_pos[0, 0]
        pose.root_pos[:, 2] -= pose.root_pos[0, 2]
        return pose.motion(skel, fps, "")

    def speed(m: Motion) -> float:
        p = m.root_world()[0][:, [0, 2]]
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum() / max(m.duration_s, 1e-9))

    # secant iterations on the hip amplitude so that the mean speed is speed_mps
    s0, s1 = 0.8, 1.2
    v0, v1 = speed(build(s0)) - style.speed_mps, speed(build(s1)) - style.speed_mps
    for _ in range(4):
        if abs(v1 - v0) < 1e-12 or abs(v1) < 1e-3 * style.speed_mps:
            break
        s0, s1, v0 = s1, float(np.clip(s1 - v1 * (s1 - s0) / (v1 - v0), 0.3, 2.0)), v1
        v1 = speed(build(s1)) - style.speed_mps
    return build(s1)


# -- standing figures: inverse kinematics for the legs -----------------------------------------
def _frames_to_quat(x: FloatArray, y: FloatArray, z: FloatArray) -> FloatArray:
    """Rotations (N, 4) wxyz whose columns are the orthonormal axes x, y, z (N, 3)."""
    mats = np.stack([x, y, z], axis=-1)
    xyzw = Rotation.from_matrix(mats).as_quat()
    return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)


def _unit(v: FloatArray) -> FloatArray:
    out: FloatArray = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return out


def _solve_legs(
    pose: _Pose,
    skel: Skeleton,
    ankles: Mapping[str, FloatArray],
    foot_yaw: Mapping[str, FloatArray],
) -> None:
    """Hip, knee and ankle rotations putting each ankle on its target (N, 3), knees over toes.

    The pelvis world transform (``pose.root_pos``, ``pose.root_rot``) is fixed; targets out
    of reach are pulled in to 99.9 % of the leg length along the hip-ankle line.
    """
    for side in ("Left", "Right"):
        hip_off = skel.offsets[_J[side + "UpLeg"]]
        l1 = float(np.linalg.norm(skel.offsets[_J[side + "Leg"]]))
        l2 = float(np.linalg.norm(skel.offsets[_J[side + "Foot"]]))
        hip = pose.root_pos + quat.rotate(pose.root_rot, hip_off)
        d = ankles[side] - hip
        dist = np.clip(np.linalg.norm(d, axis=1), abs(l1 - l2) + 1e-3, 0.999 * (l1 + l2))
        u = _unit(d)
        yaw_q = quat.yaw_rotation(foot_yaw[side])
        fwd = quat.rotate(yaw_q, np.array([0.0, 0.0, 1.0]))
        pole = _unit(fwd - np.sum(fwd * u, axis=1, keepdims=True) * u)
        cos_a = np.clip((l1 * l1 + dist * dist - l2 * l2) / (2 * l1 * dist), -1.0, 1.0)
        knee = hip + l1 * (cos_a[:, None] * u + np.sqrt(1 - cos_a**2)[:, None] * pole)
        ankle = hip + dist[:, None] * u
        frames = []
        for top, bottom in ((hip, knee), (knee, ankle)):
            y_axis = _unit(top - bottom)
            z_axis = _unit(fwd - np.sum(fwd * y_axis, axis=1, keepdims=True) * y_axis)
            frames.append(_frames_to_quat(np.cross(y_axis, z_axis), y_axis, z_axis))
        thigh_w, shank_w = frames
        foot_w = yaw_q
        pose.local[_J[side + "UpLeg"]] = quat.multiply(quat.conjugate(pose.root_rot), thigh_w)
        pose.local[_J[side + "Leg"]] = quat.multiply(quat.conjugate(thigh_w), shank_w)
        pose.local[_J[side + "Foot"]] = quat.multiply(quat.conjugate(shank_w), foot_w)


class _Standing:
    """Controls of a standing figure in its own floor frame (x left, z forward), per frame.

    Feet: ankle offsets from their neutral spots and lift (m); pelvis: offset (m) and dip
    (m, down), roll/tilt/yaw (rad); ``turn``: heading (rad); upper body via ``pose``.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        z = np.zeros
        self.foot = {side: z((n, 3)) for side in ("Left", "Right")}
        self.pelvis = z((n, 3))
        self.pelvis_angles = z((n, 3))  # roll, tilt, yaw
        self.heading = z(n)
        self.pose = _Pose(n)

    def motion(
        self, skel: Skeleton, fps: float, origin: FloatArray, heading0: float, width: float
    ) -> Motion:
        pose = self.pose
        heading = heading0 + self.heading
        yaw = quat.yaw_rotation(heading)
        ankle_h = -skel.end_sites[3][1][1]
        ankles = {}
        foot_yaw = {}
        for side, sign in (("Left", 1.0), ("Right", -1.0)):
            local = self.foot[side] + np.array([sign * width, ankle_h, 0.0])
            ankles[side] = origin + quat.rotate(yaw, local)
            foot_yaw[side] = heading + sign * np.radians(6.0)
        roll, tilt, pyaw = self.pelvis_angles.T
        pose.root_rot = quat.multiply(
            quat.yaw_rotation(heading + pyaw), _euler(roll, tilt, np.zeros_like(roll))
        )
        offset = self.pelvis * np.array([1.0, 0.0, 1.0])
        centre = origin + quat.rotate(yaw, offset)
        height = standing_pelvis_height(skel) - 0.015 - self.pelvis[:, 1]
        # keep both ankles within reach: cap the pelvis height per leg, smoothly
        reach = 0.995 * float(np.linalg.norm(skel.offsets[_J["LeftLeg"]]) * 2)
        for side in ("Left", "Right"):
            hip_off = skel.offsets[_J[side + "UpLeg"]]
            hip = centre + quat.rotate(pose.root_rot, hip_off * np.array([1.0, 0.0, 1.0]))
            dh = np.linalg.norm((ankles[side] - hip)[:, [0, 2]], axis=1)
            top = ankles[side][:, 1] - hip_off[1] + np.sqrt(np.maximum(reach**2 - dh**2, 0.0))
            tau = 0.01
            height = top - tau * np.logaddexp(0.0, (top - height) / tau) + tau * np.log(2.0)
        pose.root_pos = centre + height[:, None] * np.array([0.0, 1.0, 0.0])
        _solve_legs(pose, skel, ankles, foot_yaw)
        return pose.motion(skel, fps, "")


def _step(u: FloatArray, start: float, end: float) -> FloatArray:
    """0 before ``start`` beats, smooth rise to 1 at ``end``."""
    return _smoothstep((u - start) / (end - start))


def _lift(u: FloatArray, start: float, end: float) -> FloatArray:
    """A bump 0 -> 1 -> 0 over ``start .. end`` beats (the swing of a step)."""
    s = np.clip((u - start) / (end - start), 0.0, 1.0)
    out: FloatArray = np.sin(np.pi * s) ** 2
    return out


_MOVES = ("step_touch", "sway", "arm_raise", "turn", "knee_lift", "twist")


def _dance_move(
    fig: _Standing,
    rows: npt.NDArray[np.bool_],
    u: FloatArray,
    move: str,
    amp: float,
    s: float,
    turn_base: float,
) -> float:
    """Write one bar of ``move`` (beats ``u`` in 0..4) into ``fig`` rows; returns its turn."""
    r = np.radians
    pose = fig.pose
    pose.rows = rows
    env = _smoothstep(u / 1.0) * _smoothstep((4.0 - u) / 1.0)  # arms leave/return to rest
    bounce = 0.025 * amp * (0.5 - 0.5 * np.cos(2 * np.pi * u))  # a dip on every beat
    turn = 0.0
    left, right = ("Left", "Right") if s > 0 else ("Right", "Left")
    lf, rf = fig.foot[left], fig.foot[right]
    if move == "step_touch":
        d = 0.28 * amp
        out = -s * d  # "right" side of the move, mirrored by s
        rf[rows, 0] = out * (_step(u, 0, 1) - _step(u, 3, 4))
        rf[rows, 1] = 0.07 * (_lift(u, 0, 1) + _lift(u, 3, 4))
        lf[rows, 0] = out * (_step(u, 1, 2) - _step(u, 2, 3))
        lf[rows, 1] = 0.05 * (_lift(u, 1, 2) + _lift(u, 2, 3))
        fig.pelvis[rows, 0] = out * (_step(u, 0.2, 1.5) - _step(u, 2.2, 3.5)) * 0.9
        fig.pelvis[rows, 1] = bounce
        swing = np.sin(np.pi * u / 2)
        for side, sign in (("Left", 1.0), ("Right", -1.0)):
            pose.side(side, "Arm", z=r(15) * env, x=-r(25) * env * (1 + sign * swing))
            pose.side(side, "ForeArm", x=-r(95) * env, y=r(-20) * env)
    elif move == "sway":
        sway = np.sin(np.pi * u / 2)  # one sway per two beats
        fig.pelvis[rows, 0] = 0.06 * amp * sway * s
        fig.pelvis_angles[rows, 0] = r(4) * amp * sway * s
        fig.pelvis[rows, 1] = 0.6 * bounce
        pose.set("Spine", z=-r(6) * amp * sway * s)
        pose.set("Chest", z=-r(5) * amp * sway * s)
        for side, sign in (("Left", 1.0), ("Right", -1.0)):
            pose.side(side, "Arm", z=-r(20 + 8 * sign * sway * s) * env, x=-r(150) * env)
            pose.side(side, "ForeArm", x=-r(20) * env)
    elif move == "arm_raise":
        fig.pelvis[rows, 1] = 1.6 * bounce
        for side, phase in ((left, 0.0), (right, 1.5)):
            up = _lift(u, phase, phase + 2.5)  # one raise per arm, overlapping
            pose.side(side, "Arm", z=r(20) * (1 - 2 * up) * env, x=-r(150) * up * amp)
            pose.side(side, "ForeArm", x=-r(30) * (1 - up) * env)
        pose.set("Head", x=-r(10) * env)
    elif move == "turn":
        turn = s * (np.pi if amp < 1.0 else 2 * np.pi)
        fig.heading[rows] = turn_base + turn * _step(u, 0.0, 4.0)
        for k in range(4):
            foot = lf if k % 2 == 0 else rf
            foot[rows, 1] += 0.06 * _lift(u, k, k + 0.9)
        fig.pelvis[rows, 1] = 0.6 * bounce
        for side in ("Left", "Right"):
            pose.side(side, "Arm", z=r(70) * env * amp)
            pose.side(side, "ForeArm", x=-r(35) * env)
    elif move == "knee_lift":
        for k in range(4):
            foot = lf if k % 2 == 0 else rf
            lift = _lift(u, k, k + 1)
            foot[rows, 1] += 0.22 * amp * lift
            foot[rows, 2] += 0.12 * amp * lift
        pump = np.cos(np.pi * u)
        for side, sign in ((left, 1.0), (right, -1.0)):
            pose.side(side, "Arm", z=r(10) * env, x=-r(35) * sign * pump * env * amp)
            pose.side(side, "ForeArm", x=-r(90) * env)
        fig.pelvis_angles[rows, 0] = r(3) * pump
    elif move == "twist":
        twist = np.sin(np.pi * u) * s
        fig.pelvis_angles[rows, 2] = r(22) * amp * twist
        fig.pelvis[rows, 1] = 1.2 * bounce
        pose.set("Spine", y=-r(10) * amp * twist)
        pose.set("Chest", y=-r(15) * amp * twist)
        for side in ("Left", "Right"):
            pose.side(side, "Arm", z=r(30) * env, x=-r(20) * env)
            pose.side(side, "ForeArm", x=-r(100) * env)
    return turn


def _dance(style: DanceStyle, rng: np.random.Generator, n: int, fps: float) -> Motion:
    if not 1 <= style.phrase_moves <= len(_MOVES):
        raise StimuliError(f"phrase_moves must be 1..{len(_MOVES)}, got {style.phrase_moves}")
    if not 40.0 <= style.tempo_bpm <= 200.0:
        raise StimuliError(f"tempo_bpm must be 40..200 beats per minute, got {style.tempo_bpm}")
    skel = synthetic_skeleton(style.height_m)
    beat = 60.0 / style.tempo_bpm
    offset = rng.uniform(0.0, 4.0 * beat)
    t = np.arange(n) / fps + offset
    bars = (t // (4.0 * beat)).astype(int)
    u = (t - bars * 4.0 * beat) / beat
    phrase = [str(m) for m in rng.permutation(_MOVES)[: style.phrase_moves]]
    params = [(float(rng.uniform(0.9, 1.15)), float(rng.choice([-1.0, 1.0]))) for _ in phrase]
    fig = _Standing(n)
    heading = 0.0
    for bar in range(int(bars[0]), int(bars[-1]) + 1):
        rows = bars == bar
        k = bar % len(phrase)
        move = phrase[k]
        amp, s = params[k]
        if style.noise > 0:
            if rng.uniform() < 0.2 * style.noise:  # an occasional substitute move
                move = str(rng.choice(_MOVES))
            amp *= 1.0 + 0.08 * style.noise * rng.standard_normal()
            if rng.uniform() < 0.15 * style.noise:
                s = -s
        amp *= style.energy
        fig.heading[rows] = heading
        heading += _dance_move(fig, rows, u[rows], move, amp, s, heading)
    fig.pose.rows = slice(None)
    mod = style.noise * _smooth_noise(rng, t, 0.8, 4)
    fig.pose.add("Neck", x=np.radians(3.0) * mod[:, 0], y=np.radians(6.0) * mod[:, 1])
    fig.pose.add("Head", z=np.radians(3.0) * mod[:, 2], x=np.radians(3.0) * mod[:, 3])
    # arms and trunk vary independently of the legs, so that weightings that favour
    # different joints prefer different transitions
    free = style.noise * _smooth_noise(rng, t, beat, 8)
    for c, side in enumerate(("Left", "Right")):
        fig.pose.add(
            side + "Arm",
            z=np.radians(6.0) * free[:, 3 * c],
            x=np.radians(10.0) * free[:, 3 * c + 1],
        )
        fig.pose.add(side + "ForeArm", x=np.radians(12.0) * free[:, 3 * c + 2])
    fig.pose.add("Spine", x=np.radians(3.0) * free[:, 6])
    fig.pose.add("Chest", z=np.radians(3.0) * free[:, 7])
    origin = np.array([rng.uniform(-1, 1), 0.0, rng.uniform(-1, 1)])
    return fig.motion(skel, fps, origin, float(rng.uniform(-np.pi, np.pi)), 0.11)


def _gesture(style: GestureStyle, rng: np.random.Generator, n: int, fps: float) -> Motion:
    if style.hand not in ("right", "left", "both"):
        raise StimuliError(f"hand must be 'right', 'left' or 'both', got {style.hand!r}")
    skel = synthetic_skeleton(style.height_m)
    t = np.arange(n) / fps
    r = np.radians
    fig = _Standing(n)
    pose = fig.pose
    mod = style.noise * _smooth_noise(rng, t, 1.5, 6)
    shift = np.sin(2 * np.pi * 0.15 * t + rng.uniform(0, 2 * np.pi))
    fig.pelvis[:, 0] = 0.025 * shift + 0.01 * mod[:, 0]
    fig.pelvis_angles[:, 0] = r(2.0) * shift
    breath = np.sin(2 * np.pi * 0.25 * t)
    pose.set("Spine", z=-r(2.0) * shift, x=r(1.0) * breath)
    pose.set("Chest", x=r(1.5) * breath + r(1.0) * mod[:, 1])
    pose.set("Neck", x=r(2.0) * mod[:, 2], y=r(5.0) * mod[:, 3])
    pose.set("Head", z=r(2.0) * mod[:, 4], x=r(3.0) * mod[:, 5])
    arms = {
        side: np.zeros((n, 3)) for side in ("Left", "Right")
    }  # (z, x, y) shoulder, left semantics
    elbows = {side: np.full(n, r(10.0)) for side in ("Left", "Right")}
    for side in ("Left", "Right"):
        arms[side][:, 0] = r(5.0)
    clock = float(rng.uniform(0.2, 1.2))
    count = 0
    while clock < t[-1]:
        if style.hand == "both":
            side = "Right" if count % 2 == 0 else "Left"
        else:
            side = style.hand.capitalize()
        kind = "wave" if rng.uniform() < 0.55 else "point"
        length = float(rng.uniform(2.2, 3.4) if kind == "wave" else rng.uniform(1.6, 2.4))
        env = _smoothstep((t - clock) / 0.45) * _smoothstep((clock + length - t) / 0.45)
        if kind == "wave":
            wave = np.sin(2 * np.pi * style.wave_hz * (t - clock))
            raise_deg = float(rng.uniform(95, 115))
            arms[side] += env[:, None] * np.stack(
                [r(raise_deg) * np.ones(n), 0 * t, r(90.0) + 0 * t], 1
            )
            elbows[side] += env * (r(80.0) + r(22.0) * wave)
            pose.add("Head", y=(1 if side == "Left" else -1) * r(8.0) * env)
        else:
            spread = float(rng.uniform(0.0, 45.0))
            arms[side] += env[:, None] * np.stack([r(spread) + 0 * t, -r(85.0) + 0 * t, 0 * t], 1)
            elbows[side] -= env * r(5.0)
            sgn = 1.0 if side == "Left" else -1.0
            pose.add("Chest", y=sgn * r(0.3 * spread + 5.0) * env)
            pose.add("Head", y=sgn * r(0.5 * spread + 5.0) * env)
        clock += length + float(rng.uniform(0.6, 1.8))
        count += 1
    for side in ("Left", "Right"):
        z, x, y = arms[side].T
        pose.side(side, "Arm", z=z, x=x, y=y)
        pose.side(side, "ForeArm", x=-elbows[side])
    origin = np.array([rng.uniform(-1, 1), 0.0, rng.uniform(-1, 1)])
    return fig.motion(skel, fps, origin, float(rng.uniform(-np.pi, np.pi)), 0.12)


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
