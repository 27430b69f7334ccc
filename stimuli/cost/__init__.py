r"""The Lee et al. (2002) transition cost and cost matrices (Wang & Bodenheimer 2003, eq. 1-2).

The cost of the transition from frame ``i`` of motion A to frame ``j`` of motion B is

.. math::

    D_{ij} = d(p_i, p_j) + \nu\, d(v_i, v_j)

    d(p_i, p_j) = \|p_{i0} - p_{j0}\|^2 + \sum_k w_k \|\log(q_{jk}^{-1} q_{ik})\|^2

    d(v_i, v_j) = \|v_{i0} - v_{j0}\|^2 + \sum_k w_k \|\omega_{ik} - \omega_{jk}\|^2

with :math:`\|\log(q_j^{-1} q_i)\| = \arccos |q_i \cdot q_j|`, the geodesic norm (half the
rotation angle between the two orientations, radians in [0, pi/2]; ``q`` and ``-q`` are the
same rotation). ``k`` runs over the joints with a role whose group has a positive weight in
the :class:`~stimuli.weights.WeightSet`; joints of other groups and unmapped joints are
skipped (weight 0). Joints of A and B are matched by role, so the two motions may come from
different skeletons.

Units. Positions in metres (``Motion`` is metric; the BVH unit is fixed when loading),
angles in radians, velocities **per frame** (below). ``D`` is a sum of m^2 and rad^2 terms
(per frame for the velocity part), printed as "cost units".

The velocity term (the paper does not give its exact form). ``v_i0`` is the root's (pelvis's)
linear velocity and ``omega_ik`` each joint's angular velocity, both forward finite
differences between consecutive frames at the motion's frame rate: ``v_i0 = p_{i+1,0} - p_{i0}``
(metres per frame) and ``omega_ik = rotvec(q_ik^-1 q_{i+1,k})`` (radians per frame, the full
rotation angle, in the joint's own frame; :func:`stimuli.quaternion.angular_velocity` with
``fps=1``); the last frame repeats the previous value, a one-frame motion has zero velocity.
The same weights ``w_k`` apply. Body-frame angular velocities do not change when the whole
motion is turned or moved, so this term is invariant under the floor alignment below in both
modes. The root's angular velocity is that of its *world* rotation, so a figure turning left
does not match one turning right.

Why per frame. In SI units (m/s, rad/s) the velocity term swamps the pose term at ``nu = 1``:
on the Bandai dance (original weights) the pose part of ``D`` stays below 9 while fast arm
swings (15-25 rad/s) push a per-second velocity part into the thousands. The paper's range
(0.0993 ... 20.07 for two 10 s dance clips at 30 fps) and its finding that ``nu`` from 0 to 100
hardly matters fit velocities per frame, and so does Lee et al.'s use of frame differences;
with them two 10 s excerpts of the Bandai dance (``dataset-1_dance-short_normal_001.bvh``,
frames 400-699 against frames 1000-1299, original weights, ``nu = 1``) give 0.26 ... 7.70.
Per-second velocities are the same cost with ``nu * fps**2`` in place of ``nu``; as all the
project's motions are resampled to 30 fps (the paper's rate), ``nu`` means the same thing for
every clip.

Root terms. By default (``floor_aligned=True``) the root is compared in the floor-aligned
frame, because the stimuli translate B on the floor and turn it about the vertical so that root
position and heading match at the cut: the root position term keeps only the height
difference, the pelvis orientation compared is its world rotation with the heading
(:meth:`Motion.heading`) removed, ``yaw(-h_i) q_i0``, and the root velocity is expressed in the
heading frame, ``yaw(-h_i) v_i0``. Moving or turning B on the floor then changes nothing. With
``floor_aligned=False`` the raw global root position, world pelvis rotation and world root
velocity are used. The ``"pelvis"`` weight weighs the pelvis orientation term (and its angular
velocity); the root position and velocity terms have weight 1, as in the paper's eq. 2.

Numerics. :func:`cost_matrix` runs a fused, parallel numba kernel (prange over tiles of 4 rows,
column blocks of ``block`` columns, position and velocity terms in one pass). All "linear"
features (root height or position, ``sqrt(nu)`` times the root velocity, ``sqrt(nu w_k)`` times
each angular velocity) are centred and compared as one squared Euclidean distance, computed
directly (no ``|a|^2 + |b|^2 - 2ab`` cancellation). Both kernels compute the squared geodesic
angle from the squared chord ``m = min(|q_i - q_j|^2, |q_i + q_j|^2)``, which is accurate in
relative terms even for tiny angles, as ``(2 asin(sqrt(m) / 2))^2 = m G(m)`` with a polynomial
``G`` (no ``sqrt``, ``asin`` or ``acos``, so the loops vectorise). The float32 kernel uses
``G`` of degree 8 (relative error < 2e-8, about 1e-7 evaluated in float32) on quaternions
first expressed relative to each joint's mean rotation (:func:`_same_hemisphere`: same
geodesic distances, small components, nearby rotations in one hemisphere), and agrees with a
per-pair scipy reference to better than 1e-6 of the matrix's maximum on every clip of
``../shared/mocap``, still ones included. The float64 kernel uses ``G`` of degree 16 (relative
error < 2e-14) and agrees with the
reference to 1e-9 relative (in practice about 1e-13). Without numba a blocked
numpy implementation gives the same results, slower.

Memory. Besides the ``N x M`` result (``N M`` times 4 or 8 bytes) and the per-frame features
(``(N + M) (6 + 7 K)`` numbers), the numba path holds 4 rows of ``block`` accumulators per
thread (8 KiB per thread for the float32 default of 512 columns); the numpy path holds about
8 arrays of ``block x block`` (16 MiB for ``block = 512`` in float64). So the peak is the
output plus O(N + M) plus a constant, for any ``N``, ``M``.
"""

from __future__ import annotations

import functools
import logging
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from stimuli import quaternion as quat
from stimuli.errors import ShapeError
from stimuli.motion import Motion
from stimuli.roles import ROLE_GROUPS, Role
from stimuli.weights import OPTIMIZED, WeightSet

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
Backend = Literal["auto", "numba", "numpy"]

PROGRESS_MIN_CELLS = 20_000_000
"""Matrices with more cells than this show a progress bar (on a terminal) by default."""

NUMBA_BLOCK = 512
"""Default column block of the numba kernel: 4 rows x 512 float32 accumulators stay in L1, B's
features for 512 columns (about 240 KiB for 16 joints) in L2."""

NUMPY_BLOCK = 512
"""Default tile side of the numpy fallback."""

PARALLEL_CHUNK = 8
"""prange iterations (tiles of 4 rows, or rows for float64) handed to a thread at a time."""

# theta^2 = (2 asin(sqrt(m) / 2))^2 = m G(m) for the squared chord m = min(|q_i - q_j|^2,
# |q_i + q_j|^2) in [0, 2]; G of degree 16 (Chebyshev least squares, highest degree first):
# relative error < 2e-14 on [0, 2], so the float64 kernel keeps full relative accuracy for tiny
# angles without sqrt or asin (and vectorises).
CHORD2_COEFFS: tuple[float, ...] = (
    3.4324325170377813e-10,
    -4.205058507957181e-09,
    2.472847812582854e-08,
    -8.81004957902086e-08,
    2.1557049947886375e-07,
    -3.6582322794564964e-07,
    4.93388944898379e-07,
    -3.3362523992847516e-07,
    8.1739450928418e-07,
    2.267256177632544e-06,
    1.195407962468865e-05,
    6.010842289405987e-05,
    0.00031746341764019855,
    0.001785713915055548,
    0.011111111136573221,
    0.083333333332524,
    1.0000000000000078,
)


CHORD2_F32_COEFFS: tuple[float, ...] = (
    5.617674283330828e-06,
    -2.524469968929047e-05,
    7.979473395540798e-05,
    -3.127165030342304e-05,
    0.00038816001402027146,
    0.0017549457380182604,
    0.011118012580772468,
    0.0833326825850956,
    1.000000014900988,
)
"""The float32 kernel's G, degree 8 (``fit_chord2(8)``): relative error < 2e-8 on [0, 2] in
exact arithmetic, about 1e-7 evaluated in float32. Relative accuracy matters: a motion that
barely moves has tiny costs, and a fit for absolute error (as of ``arccos(x)^2``) would be
off by more than 1e-6 of such a matrix's maximum."""


def fit_chord2(degree: int = 16) -> tuple[float, ...]:
    """Coefficients (highest first) of G with (2 asin(sqrt(m)/2))^2 ~ m G(m) on [0, 2]."""
    m = np.linspace(0.0, 2.0, 400001)[1:]
    g = 4.0 * np.arcsin(np.sqrt(m) / 2.0) ** 2 / m
    c = np.polynomial.chebyshev.chebfit(m - 1.0, g, degree)
    p = np.polynomial.Polynomial(np.polynomial.chebyshev.cheb2poly(c))
    return tuple(float(a) for a in p(np.polynomial.Polynomial([-1.0, 1.0])).coef[::-1])


def chord2_poly(m: npt.ArrayLike) -> FloatArray:
    """The float64 kernel's squared geodesic angle from the squared chord ``m`` in [0, 2]."""
    mm = np.clip(np.asarray(m, dtype=np.float64), 0.0, 2.0)
    acc = np.full_like(mm, CHORD2_COEFFS[0])
    for c in CHORD2_COEFFS[1:]:
        acc = acc * mm + c
    out: FloatArray = mm * acc
    return out


# -- per-frame features ------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FrameFeatures:
    """The per-frame quantities the cost compares, for ``K`` selected joints.

    Attributes
    ----------
    name
        The motion's name.
    fps
        Frame rate, frames per second.
    floor_aligned
        Whether the root quantities are in the floor-aligned frame (see the module docstring).
    up_index
        The vertical world axis (1 for Y-up, 2 for Z-up).
    keys
        ``(K,)`` role keys used to match joints between motions: the role value, with
        ``"#n"`` appended for the n-th further joint of a repeated role (fingers).
    joint_names
        ``(K,)`` joint names in the motion.
    groups
        ``(K,)`` role group of each joint.
    weights
        ``(K,)`` weight of each joint (its group's weight), ``> 0``.
    root_position
        ``(N, 3)`` root position, metres; floor-aligned: only the vertical component, the
        horizontal ones are 0.
    root_velocity
        ``(N, 3)`` root linear velocity, metres per frame; floor-aligned: in the heading frame.
    rotations
        ``(N, K, 4)`` unit quaternions (wxyz) compared by the geodesic norm: the local joint
        rotation, except for the root joint, whose world rotation (yaw-free if floor-aligned)
        is used.
    angular_velocity
        ``(N, K, 3)`` body-frame angular velocities, radians per frame.
    """

    name: str
    fps: float
    floor_aligned: bool
    up_index: int
    keys: tuple[str, ...]
    joint_names: tuple[str, ...]
    groups: tuple[str, ...]
    weights: FloatArray
    root_position: FloatArray
    root_velocity: FloatArray
    rotations: FloatArray
    angular_velocity: FloatArray

    @property
    def n_frames(self) -> int:
        """Number of frames ``N``."""
        return int(self.root_position.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of selected joints ``K``."""
        return len(self.keys)

    def select(self, keys: Sequence[str]) -> FrameFeatures:
        """The same features restricted to (and ordered by) ``keys``, all of which must exist."""
        index = {k: n for n, k in enumerate(self.keys)}
        idx = [index[k] for k in keys]
        return FrameFeatures(
            name=self.name,
            fps=self.fps,
            floor_aligned=self.floor_aligned,
            up_index=self.up_index,
            keys=tuple(keys),
            joint_names=tuple(self.joint_names[n] for n in idx),
            groups=tuple(self.groups[n] for n in idx),
            weights=self.weights[idx],
            root_position=self.root_position,
            root_velocity=self.root_velocity,
            rotations=self.rotations[:, idx],
            angular_velocity=self.angular_velocity[:, idx],
        )


def _role_keys(motion: Motion) -> list[tuple[str, int, Role]]:
    """``(key, joint index, role)`` for every mapped joint, in skeleton order."""
    seen: dict[Role, int] = {}
    out: list[tuple[str, int, Role]] = []
    for k, name in enumerate(motion.joint_names):
        role = motion.roles.get(name)
        if role is None:
            continue
        n = seen.get(role, 0)
        seen[role] = n + 1
        out.append((role.value if n == 0 else f"{role.value}#{n}", k, role))
    return out


def _linear_velocity(p: FloatArray, fps: float) -> FloatArray:
    """Forward differences along axis 0 times ``fps`` (1: per frame); the last repeats."""
    if p.shape[0] < 2:
        return np.zeros_like(p)
    d = (p[1:] - p[:-1]) * fps
    out: FloatArray = np.concatenate([d, d[-1:]], axis=0)
    return out


def _features(
    motion: Motion, floor_aligned: bool, weight_of: Callable[[str], float], keep_zero: bool
) -> FrameFeatures:
    pos, rot = motion.root_world()
    fps = motion.fps
    # velocities per frame (see the module docstring): differences between frames
    vel = _linear_velocity(pos, 1.0)
    root_omega = quat.angular_velocity(rot, 1.0)  # body frame of the world rotation
    if floor_aligned:
        up = motion.up_index
        unyaw = quat.yaw_rotation(-motion.heading(), up)
        rot_cmp = quat.multiply(unyaw, rot)
        vel = quat.rotate(unyaw, vel)
        height = np.zeros_like(pos)
        height[:, up] = pos[:, up]
        pos = height
    else:
        rot_cmp = rot
    root = motion.root_index
    chosen = [
        (key, k, role)
        for key, k, role in _role_keys(motion)
        if keep_zero or weight_of(role.group) > 0.0
    ]
    idx = [k for _, k, _ in chosen]
    rotations = motion.rotations[:, idx].copy()
    omega = quat.angular_velocity(motion.rotations[:, idx], 1.0)
    for n, k in enumerate(idx):
        if k == root:
            rotations[:, n] = rot_cmp
            omega[:, n] = root_omega
    names = motion.joint_names
    return FrameFeatures(
        name=motion.name,
        fps=fps,
        floor_aligned=floor_aligned,
        up_index=motion.up_index,
        keys=tuple(key for key, _, _ in chosen),
        joint_names=tuple(names[k] for k in idx),
        groups=tuple(role.group for _, _, role in chosen),
        weights=np.array([weight_of(role.group) for _, _, role in chosen], dtype=np.float64),
        root_position=pos,
        root_velocity=vel,
        rotations=rotations.reshape(motion.n_frames, len(idx), 4),
        angular_velocity=omega.reshape(motion.n_frames, len(idx), 3),
    )


def frame_features(
    motion: Motion, weights: WeightSet = OPTIMIZED, floor_aligned: bool = True
) -> FrameFeatures:
    """The per-frame root and joint quantities of ``motion`` that the cost compares.

    Parameters
    ----------
    motion
        ``N`` frames.
    weights
        Selects the joints: those whose role group has a positive weight.
    floor_aligned
        Root quantities in the floor-aligned frame (default) or raw global coordinates.

    Returns
    -------
    FrameFeatures
        Root position ``(N, 3)`` m, root velocity ``(N, 3)`` metres per frame, joint
        rotations ``(N, K, 4)`` and angular velocities ``(N, K, 3)`` radians per frame (see
        the module docstring: velocities are per frame, not per second).
    """
    if not isinstance(motion, Motion):
        raise ShapeError(f"motion must be a stimuli.Motion, got {type(motion).__name__}")
    return _features(motion, floor_aligned, weights.weight, keep_zero=False)


def _common(fa: FrameFeatures, fb: FrameFeatures) -> tuple[FrameFeatures, FrameFeatures]:
    """Both feature sets restricted to the joint keys they share (A's order)."""
    if fa.keys == fb.keys:
        return fa, fb
    in_b = set(fb.keys)
    keys = [k for k in fa.keys if k in in_b]
    missing = sorted(set(fa.keys) ^ in_b)
    if missing:
        log.warning(
            "roles %s are in only one of %r and %r: their terms are left out of the cost",
            missing,
            fa.name,
            fb.name,
        )
    return fa.select(keys), fb.select(keys)


def _check_pair(a: Motion, b: Motion) -> None:
    for name, m in (("a", a), ("b", b)):
        if not isinstance(m, Motion):
            raise ShapeError(f"{name} must be a stimuli.Motion, got {type(m).__name__}")
    if not math.isclose(a.fps, b.fps, rel_tol=1e-9):
        raise ShapeError(
            f"motion a ({a.name!r}) is at {a.fps:g} fps and b ({b.name!r}) at {b.fps:g} fps: "
            f"resample one of them (stimuli.resample) so both have the same frame rate"
        )
    if a.up_axis != b.up_axis:
        raise ShapeError(
            f"motion a ({a.name!r}) is {a.up_axis.upper()}-up and b ({b.name!r}) "
            f"{b.up_axis.upper()}-up: both motions must have the same up axis"
        )


def _check_nu(nu: float | None, weights: WeightSet) -> float:
    value = weights.nu if nu is None else nu
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0.0:
        raise ShapeError(f"nu must be a finite number >= 0, got {value!r}")
    if not math.isfinite(value):
        raise ShapeError(f"nu must be a finite number >= 0, got {value!r}")
    return float(value)


def _check_dtype(dtype: npt.DTypeLike) -> np.dtype[Any]:
    dt = np.dtype(dtype)
    if dt not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ShapeError(f"dtype must be float32 or float64, got {dt}")
    return dt


# -- kernel inputs -----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Prepared:
    """Kernel inputs in the kernel's dtype; A row-major, B transposed (frames contiguous)."""

    root_a: npt.NDArray[Any]  # (N, L) root height (or position) and sqrt(nu) root velocity
    quat_a: npt.NDArray[Any]  # (N, K, 4)
    omega_a: npt.NDArray[Any]  # (N, K, 3) sqrt(nu w_k) omega_k
    root_bt: npt.NDArray[Any]  # (L, M)
    quat_bt: npt.NDArray[Any]  # (K, 4, M)
    omega_bt: npt.NDArray[Any]  # (K, 3, M)
    w: npt.NDArray[Any]  # (K,)
    # float32: (11,) = G's 9 coefficients (highest first), then 2.0 (the largest squared
    # chord) and 4.0; float64: (18,) = the 17 chord-polynomial coefficients, then 1.0
    consts: npt.NDArray[Any]

    @property
    def n(self) -> int:
        return int(self.root_a.shape[0])

    @property
    def m(self) -> int:
        return int(self.root_bt.shape[1])

    def rows(self, idx: slice | npt.NDArray[np.intp]) -> _Prepared:
        """The inputs for rows ``idx`` of A only."""
        return _Prepared(
            np.ascontiguousarray(self.root_a[idx]),
            np.ascontiguousarray(self.quat_a[idx]),
            np.ascontiguousarray(self.omega_a[idx]),
            self.root_bt,
            self.quat_bt,
            self.omega_bt,
            self.w,
            self.consts,
        )


def _root_linear(f: FrameFeatures, nu: float) -> FloatArray:
    """``(N, L)``: root height (floor-aligned) or position (raw), then sqrt(nu) v if nu > 0."""
    dims = [f.up_index] if f.floor_aligned else [0, 1, 2]
    cols = [f.root_position[:, dims]]
    if nu > 0.0:
        cols.append(math.sqrt(nu) * f.root_velocity)
    return np.concatenate(cols, axis=1)


def _same_hemisphere(rot_a: FloatArray, rot_b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Express each joint's rotations relative to that joint's mean, in one hemisphere.

    The float32 kernel works from the squared chord ``|q_a - q_b|^2``. Left-multiplying both
    quaternions by the same ``r^-1`` leaves every geodesic distance unchanged, and with ``r``
    the joint's mean rotation the results sit near the identity: their vector parts are small,
    so float32 stores them with small absolute error, and ``w >= 0`` puts nearby rotations in
    the same hemisphere (``w >= 0`` on the raw quaternions would not: joints that rest near a
    half turn, like the Bandai thighs, have ``w`` near 0). The mean is the principal
    eigenvector of ``sum q q^T`` over both motions (Markley et al. 2007).
    """
    both = np.concatenate([rot_a, rot_b], axis=0).transpose(1, 0, 2)  # (K, N + M, 4)
    scatter = both.transpose(0, 2, 1) @ both  # (K, 4, 4)
    w, x, y, z = np.moveaxis(np.linalg.eigh(scatter)[1][..., -1], -1, 0)  # the means (K,)
    # left multiplication by the conjugate mean as a 4x4 matrix per joint: q -> L q
    left = np.stack(
        [
            np.stack([w, x, y, z], -1),
            np.stack([-x, w, z, -y], -1),
            np.stack([-y, -z, w, x], -1),
            np.stack([-z, y, -x, w], -1),
        ],
        axis=-2,
    )  # (K, 4, 4)
    out = []
    for rot in (rot_a, rot_b):
        rel = rot.transpose(1, 0, 2) @ left.transpose(0, 2, 1)  # (K, N, 4)
        rel = np.where(rel[..., :1] < 0.0, -rel, rel)
        out.append(np.ascontiguousarray(rel.transpose(1, 0, 2)))
    return out[0], out[1]


def _prepare(fa: FrameFeatures, fb: FrameFeatures, nu: float, dtype: np.dtype[Any]) -> _Prepared:
    root_a, root_b = _root_linear(fa, nu), _root_linear(fb, nu)
    scale = np.sqrt(nu * fa.weights)[None, :, None]
    om_a, om_b = scale * fa.angular_velocity, scale * fb.angular_velocity
    # centre: differences are unchanged, the float32 rounding of the values gets smaller
    if fa.n_frames and fb.n_frames:
        for x, y, axes in ((root_a, root_b, 0), (om_a, om_b, 0)):
            both = np.concatenate([x, y], axis=axes)
            centre = 0.5 * (both.min(axis=0) + both.max(axis=0))
            x -= centre
            y -= centre
    if dtype == np.float32:  # G's coefficients, then the largest squared chord and 4
        consts = np.array([*CHORD2_F32_COEFFS, 2.0, 4.0])
    else:
        consts = np.array([*CHORD2_COEFFS, 1.0])
    rot_a, rot_b = fa.rotations, fb.rotations
    if dtype == np.float32 and fa.n_frames and fb.n_frames:
        rot_a, rot_b = _same_hemisphere(rot_a, rot_b)
    return _Prepared(
        root_a=np.ascontiguousarray(root_a, dtype=dtype),
        quat_a=np.ascontiguousarray(rot_a, dtype=dtype),
        omega_a=np.ascontiguousarray(om_a, dtype=dtype),
        root_bt=np.ascontiguousarray(root_b.T, dtype=dtype),
        quat_bt=np.ascontiguousarray(np.transpose(rot_b, (1, 2, 0)), dtype=dtype),
        omega_bt=np.ascontiguousarray(np.transpose(om_b, (1, 2, 0)), dtype=dtype),
        w=np.ascontiguousarray(fa.weights, dtype=dtype),
        consts=consts.astype(dtype),
    )


# -- kernels -----------------------------------------------------------------------------------
# numba is imported on first use (not when ``stimuli`` is imported): see _numba_kernels().
prange: Any = range  # rebound to numba.prange before the kernels are compiled
_acos2_poly: Any = None  # rebound to the jitted polynomials before the kernels are compiled
_chord2_poly: Any = None


def _acos2_poly_py(m: Any, c: Any) -> Any:
    # the squared geodesic angle m G(m) from the squared chord m, G of degree 8 (c[0..8],
    # highest first): float32, relative accuracy about 1e-7 (CHORD2_F32_COEFFS)
    p = c[0]
    p = p * m + c[1]
    p = p * m + c[2]
    p = p * m + c[3]
    p = p * m + c[4]
    p = p * m + c[5]
    p = p * m + c[6]
    p = p * m + c[7]
    p = p * m + c[8]
    return m * p


def _chord2_poly_py(m: Any, c: Any) -> Any:
    # m G(m) with G's 17 coefficients c[0..16] (highest first)
    p = c[0]
    p = p * m + c[1]
    p = p * m + c[2]
    p = p * m + c[3]
    p = p * m + c[4]
    p = p * m + c[5]
    p = p * m + c[6]
    p = p * m + c[7]
    p = p * m + c[8]
    p = p * m + c[9]
    p = p * m + c[10]
    p = p * m + c[11]
    p = p * m + c[12]
    p = p * m + c[13]
    p = p * m + c[14]
    p = p * m + c[15]
    p = p * m + c[16]
    return m * p


def _poly_kernel_py(
    root_a: Any,
    quat_a: Any,
    omega_a: Any,
    root_bt: Any,
    quat_bt: Any,
    omega_bt: Any,
    w: Any,
    c: Any,
    out: Any,
    block: int,
) -> None:  # pragma: no cover - compiled by numba; the python body is not run
    # float32: tiles of 4 rows of A x `block` columns of B; per joint one fused pass over the
    # columns (geodesic term by the polynomial + angular velocity term), B's values loaded once
    # for 4 rows.
    n = root_a.shape[0]
    n_root = root_a.shape[1]
    n_q = quat_a.shape[1]
    m = out.shape[1]
    two = c[9]
    four = c[10]
    for t in prange((n + 3) // 4):
        i0 = 4 * t
        i1 = min(i0 + 1, n - 1)
        i2 = min(i0 + 2, n - 1)
        i3 = min(i0 + 3, n - 1)
        acc0 = np.empty(block, dtype=out.dtype)
        acc1 = np.empty(block, dtype=out.dtype)
        acc2 = np.empty(block, dtype=out.dtype)
        acc3 = np.empty(block, dtype=out.dtype)
        for j0 in range(0, m, block):
            nb = min(block, m - j0)
            for jj in range(nb):
                acc0[jj] = 0
                acc1[jj] = 0
                acc2[jj] = 0
                acc3[jj] = 0
            for d in range(n_root):
                a0 = root_a[i0, d]
                a1 = root_a[i1, d]
                a2 = root_a[i2, d]
                a3 = root_a[i3, d]
                row = root_bt[d, j0 : j0 + nb]
                for jj in range(nb):
                    b = row[jj]
                    t0 = a0 - b
                    t1 = a1 - b
                    t2 = a2 - b
                    t3 = a3 - b
                    acc0[jj] += t0 * t0
                    acc1[jj] += t1 * t1
                    acc2[jj] += t2 * t2
                    acc3[jj] += t3 * t3
            for k in range(n_q):
                wk = w[k]
                p00, p01, p02, p03 = (
                    quat_a[i0, k, 0],
                    quat_a[i0, k, 1],
                    quat_a[i0, k, 2],
                    quat_a[i0, k, 3],
                )
                p10, p11, p12, p13 = (
                    quat_a[i1, k, 0],
                    quat_a[i1, k, 1],
                    quat_a[i1, k, 2],
                    quat_a[i1, k, 3],
                )
                p20, p21, p22, p23 = (
                    quat_a[i2, k, 0],
                    quat_a[i2, k, 1],
                    quat_a[i2, k, 2],
                    quat_a[i2, k, 3],
                )
                p30, p31, p32, p33 = (
                    quat_a[i3, k, 0],
                    quat_a[i3, k, 1],
                    quat_a[i3, k, 2],
                    quat_a[i3, k, 3],
                )
                o00, o01, o02 = omega_a[i0, k, 0], omega_a[i0, k, 1], omega_a[i0, k, 2]
                o10, o11, o12 = omega_a[i1, k, 0], omega_a[i1, k, 1], omega_a[i1, k, 2]
                o20, o21, o22 = omega_a[i2, k, 0], omega_a[i2, k, 1], omega_a[i2, k, 2]
                o30, o31, o32 = omega_a[i3, k, 0], omega_a[i3, k, 1], omega_a[i3, k, 2]
                qb0 = quat_bt[k, 0, j0 : j0 + nb]
                qb1 = quat_bt[k, 1, j0 : j0 + nb]
                qb2 = quat_bt[k, 2, j0 : j0 + nb]
                qb3 = quat_bt[k, 3, j0 : j0 + nb]
                ob0 = omega_bt[k, 0, j0 : j0 + nb]
                ob1 = omega_bt[k, 1, j0 : j0 + nb]
                ob2 = omega_bt[k, 2, j0 : j0 + nb]
                for jj in range(nb):
                    b0, b1, b2, b3 = qb0[jj], qb1[jj], qb2[jj], qb3[jj]
                    e0, e1, e2 = ob0[jj], ob1[jj], ob2[jj]
                    # squared chord m = min(|q_a - q_b|^2, |q_a + q_b|^2) = min(c, 4 - c) for
                    # unit quaternions: accurate in float32 for small angles, where
                    # 1 - (float32 dot) would lose them (see _same_hemisphere)
                    f0, f1, f2, f3 = p00 - b0, p01 - b1, p02 - b2, p03 - b3
                    g0, g1, g2, g3 = p10 - b0, p11 - b1, p12 - b2, p13 - b3
                    k0, k1, k2, k3 = p20 - b0, p21 - b1, p22 - b2, p23 - b3
                    l0, l1, l2, l3 = p30 - b0, p31 - b1, p32 - b2, p33 - b3
                    c0 = f0 * f0 + f1 * f1 + f2 * f2 + f3 * f3
                    c1 = g0 * g0 + g1 * g1 + g2 * g2 + g3 * g3
                    c2 = k0 * k0 + k1 * k1 + k2 * k2 + k3 * k3
                    c3 = l0 * l0 + l1 * l1 + l2 * l2 + l3 * l3
                    x0 = min(min(c0, four - c0), two)
                    x1 = min(min(c1, four - c1), two)
                    x2 = min(min(c2, four - c2), two)
                    x3 = min(min(c3, four - c3), two)
                    u0, u1, u2 = o00 - e0, o01 - e1, o02 - e2
                    v0, v1, v2 = o10 - e0, o11 - e1, o12 - e2
                    s0, s1, s2 = o20 - e0, o21 - e1, o22 - e2
                    r0, r1, r2 = o30 - e0, o31 - e1, o32 - e2
                    acc0[jj] += wk * _acos2_poly(x0, c) + (u0 * u0 + u1 * u1 + u2 * u2)
                    acc1[jj] += wk * _acos2_poly(x1, c) + (v0 * v0 + v1 * v1 + v2 * v2)
                    acc2[jj] += wk * _acos2_poly(x2, c) + (s0 * s0 + s1 * s1 + s2 * s2)
                    acc3[jj] += wk * _acos2_poly(x3, c) + (r0 * r0 + r1 * r1 + r2 * r2)
            out[i0, j0 : j0 + nb] = acc0[:nb]
            if i0 + 1 < n:
                out[i0 + 1, j0 : j0 + nb] = acc1[:nb]
            if i0 + 2 < n:
                out[i0 + 2, j0 : j0 + nb] = acc2[:nb]
            if i0 + 3 < n:
                out[i0 + 3, j0 : j0 + nb] = acc3[:nb]


def _chord_kernel_py(
    root_a: Any,
    quat_a: Any,
    omega_a: Any,
    root_bt: Any,
    quat_bt: Any,
    omega_bt: Any,
    w: Any,
    c: Any,
    out: Any,
    block: int,
) -> None:  # pragma: no cover - compiled by numba; the python body is not run
    # float64: one row at a time; squared geodesic angle from the squared chord by the
    # degree-16 polynomial (no fastmath: IEEE order, the same bits in every row subset)
    lim = c[17] + c[17]  # the squared chord of unit quaternions is at most 2
    n = root_a.shape[0]
    n_root = root_a.shape[1]
    n_q = quat_a.shape[1]
    m = out.shape[1]
    for i in prange(n):
        acc = np.empty(block, dtype=out.dtype)
        for j0 in range(0, m, block):
            nb = min(block, m - j0)
            for jj in range(nb):
                acc[jj] = 0.0
            for d in range(n_root):
                a = root_a[i, d]
                row = root_bt[d, j0 : j0 + nb]
                for jj in range(nb):
                    t = a - row[jj]
                    acc[jj] += t * t
            for k in range(n_q):
                wk = w[k]
                p0, p1, p2, p3 = quat_a[i, k, 0], quat_a[i, k, 1], quat_a[i, k, 2], quat_a[i, k, 3]
                o0, o1, o2 = omega_a[i, k, 0], omega_a[i, k, 1], omega_a[i, k, 2]
                qb0 = quat_bt[k, 0, j0 : j0 + nb]
                qb1 = quat_bt[k, 1, j0 : j0 + nb]
                qb2 = quat_bt[k, 2, j0 : j0 + nb]
                qb3 = quat_bt[k, 3, j0 : j0 + nb]
                ob0 = omega_bt[k, 0, j0 : j0 + nb]
                ob1 = omega_bt[k, 1, j0 : j0 + nb]
                ob2 = omega_bt[k, 2, j0 : j0 + nb]
                for jj in range(nb):
                    b0, b1, b2, b3 = qb0[jj], qb1[jj], qb2[jj], qb3[jj]
                    d0, d1, d2, d3 = p0 - b0, p1 - b1, p2 - b2, p3 - b3
                    s0, s1, s2, s3 = p0 + b0, p1 + b1, p2 + b2, p3 + b3
                    chord2 = min(
                        d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3,
                        s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3,
                        lim,
                    )
                    u0, u1, u2 = o0 - ob0[jj], o1 - ob1[jj], o2 - ob2[jj]
                    acc[jj] += wk * _chord2_poly(chord2, c) + (u0 * u0 + u1 * u1 + u2 * u2)
            out[i, j0 : j0 + nb] = acc[:nb]


@functools.cache
def _numba_kernels() -> tuple[Callable[..., None], Callable[..., None]] | None:
    """The jitted ``(float32 polynomial, float64 chord)`` kernels, or None without numba.

    Compiled lazily on first call of each dtype; ``cache=True`` keeps the machine code in
    ``stimuli/__pycache__`` so later processes load it in well under a second.
    """
    global prange, _acos2_poly, _chord2_poly
    try:
        import numba
    except ImportError:  # pragma: no cover - exercised only where numba is absent
        log.warning("numba is not importable: using the (slower) numpy cost-matrix path")
        return None
    prange = numba.prange
    _acos2_poly = numba.njit(inline="always", fastmath=True, cache=True)(_acos2_poly_py)
    _chord2_poly = numba.njit(inline="always", cache=True)(_chord2_poly_py)
    poly = numba.njit(parallel=True, fastmath=True, cache=True)(_poly_kernel_py)
    chord = numba.njit(parallel=True, cache=True)(_chord_kernel_py)
    return poly, chord


def have_numba() -> bool:
    """Whether the numba kernels are available (else :func:`cost_matrix` uses numpy)."""
    return _numba_kernels() is not None


def _numpy_tile(prep: _Prepared, rows: slice, cols: slice, out: npt.NDArray[Any]) -> None:
    """One tile of the cost matrix with numpy (the fallback path), in ``out``'s dtype.

    The geodesic angle uses the chord form, as the float64 kernel does.
    """
    dt = out.dtype
    ra, rb = prep.root_a[rows], prep.root_bt[:, cols]
    acc = np.zeros((ra.shape[0], rb.shape[1]), dtype=dt)
    for d in range(ra.shape[1]):
        t = ra[:, d, None] - rb[None, d, :]
        acc += t * t
    qa, qb = prep.quat_a[rows], prep.quat_bt[:, :, cols]
    oa, ob = prep.omega_a[rows], prep.omega_bt[:, :, cols]
    for k in range(qa.shape[1]):
        diff = np.zeros_like(acc)
        summ = np.zeros_like(acc)
        for c in range(4):
            d_ = qa[:, k, c, None] - qb[None, k, c, :]
            s_ = qa[:, k, c, None] + qb[None, k, c, :]
            diff += d_ * d_
            summ += s_ * s_
        half_chord = 0.5 * np.sqrt(np.minimum(diff, summ))
        theta = 2.0 * np.arcsin(np.minimum(half_chord, dt.type(1.0)))
        acc += prep.w[k] * (theta * theta)
        for c in range(3):
            u = oa[:, k, c, None] - ob[None, k, c, :]
            acc += u * u
    out[rows, cols] = acc


def _run(
    prep: _Prepared,
    out: npt.NDArray[Any],
    *,
    backend: Backend,
    block: int | None,
    progress: bool | None,
    label: str,
) -> None:
    n, m = prep.n, prep.m
    if n == 0 or m == 0:
        return
    kernels = _numba_kernels() if backend != "numpy" else None
    if backend == "numba" and kernels is None:  # pragma: no cover
        raise ShapeError("backend='numba' was asked for but numba cannot be imported")
    show = (
        progress
        if progress is not None
        else (n * m > PROGRESS_MIN_CELLS and bool(getattr(sys.stderr, "isatty", lambda: False)()))
    )
    if kernels is not None:
        blk = NUMBA_BLOCK if block is None else block
        # about 100 chunks when a bar is shown, else one call (the best parallel efficiency)
        step = n if not show else max(64, 4 * math.ceil(n / 400))
    else:
        blk = NUMPY_BLOCK if block is None else block
        step = blk
    bar: Any = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="row", desc=label, file=sys.stderr, leave=False)
    try:
        for r0 in range(0, n, step):
            r1 = min(r0 + step, n)
            if kernels is not None:
                sub = prep if (r0, r1) == (0, n) else prep.rows(slice(r0, r1))
                args = (sub.root_a, sub.quat_a, sub.omega_a, sub.root_bt, sub.quat_bt, sub.omega_bt)
                import numba

                # dynamic scheduling: on a shared machine a busy core does not hold up the rest
                with numba.parallel_chunksize(PARALLEL_CHUNK):
                    if out.dtype == np.float32:
                        kernels[0](*args, sub.w, sub.consts, out[r0:r1], blk)
                    else:
                        kernels[1](*args, sub.w, sub.consts, out[r0:r1], blk)
            else:
                for c0 in range(0, m, blk):
                    _numpy_tile(prep, slice(r0, r1), slice(c0, min(c0 + blk, m)), out)
            if bar is not None:
                bar.update(r1 - r0)
    finally:
        if bar is not None:
            bar.close()


def _check_block(block: int | None) -> None:
    if block is not None and (isinstance(block, bool) or not isinstance(block, int) or block < 1):
        raise ShapeError(f"block must be a positive integer (columns per tile), got {block!r}")


def cost_matrix(
    a: Motion,
    b: Motion | None = None,
    *,
    weights: WeightSet = OPTIMIZED,
    nu: float | None = None,
    floor_aligned: bool = True,
    dtype: npt.DTypeLike = np.float32,
    block: int | None = None,
    progress: bool | None = None,
    backend: Backend = "auto",
) -> npt.NDArray[Any]:
    """The Lee transition cost of every frame pair: ``D[i, j]`` from frame i of A to frame j of B.

    Parameters
    ----------
    a
        Motion A, ``N`` frames.
    b
        Motion B, ``M`` frames, at the same frame rate; ``None`` compares A with itself.
    weights
        The joint weights by role group (default :data:`~stimuli.weights.OPTIMIZED`).
    nu
        Weight of the velocity term; ``None`` takes ``weights.nu``.
    floor_aligned
        Compare the root in the floor-aligned frame (default) or in raw global coordinates.
    dtype
        ``np.float32`` (default: the fast polynomial kernel, error < 1e-6 of ``D.max()``) or
        ``np.float64`` (error < 1e-9 relative).
    block
        Columns per tile (numba, default 512) or tile side (numpy, default 512).
    progress
        Show a tqdm bar on stderr: ``None`` (default) when ``N M`` > 2e7 and stderr is a
        terminal, ``True`` always, ``False`` never.
    backend
        ``"auto"`` (numba when importable), ``"numba"`` or ``"numpy"``.

    Returns
    -------
    ndarray
        ``(N, M)`` costs, ``>= 0``, in mixed units: m^2 + rad^2 + (m/frame)^2 + (rad/frame)^2.

    Notes
    -----
    Peak memory beyond the result is O(N + M) plus a constant (see the module docstring).
    """
    b_ = a if b is None else b
    _check_pair(a, b_)
    nu_ = _check_nu(nu, weights)
    dt = _check_dtype(dtype)
    _check_block(block)
    if backend not in ("auto", "numba", "numpy"):
        raise ShapeError(f"backend must be 'auto', 'numba' or 'numpy', got {backend!r}")
    fa = frame_features(a, weights, floor_aligned)
    fb = fa if b_ is a else frame_features(b_, weights, floor_aligned)
    fa, fb = _common(fa, fb)
    prep = _prepare(fa, fb, nu_, dt)
    out = np.empty((prep.n, prep.m), dtype=dt)
    _run(prep, out, backend=backend, block=block, progress=progress, label="cost matrix")
    return out


def cost_rows(
    a: Motion,
    rows: npt.ArrayLike,
    b: Motion | None = None,
    *,
    weights: WeightSet = OPTIMIZED,
    nu: float | None = None,
    floor_aligned: bool = True,
    dtype: npt.DTypeLike = np.float64,
    backend: Backend = "auto",
) -> npt.NDArray[Any]:
    """Rows ``rows`` of :func:`cost_matrix` (same kernel, same values): ``(len(rows), M)``.

    Velocities come from the whole motion A, so the rows equal those of the full matrix.
    """
    b_ = a if b is None else b
    _check_pair(a, b_)
    nu_ = _check_nu(nu, weights)
    dt = _check_dtype(dtype)
    idx = _check_frames(rows, a.n_frames, "rows")
    fa = frame_features(a, weights, floor_aligned)
    fb = fa if b_ is a else frame_features(b_, weights, floor_aligned)
    fa, fb = _common(fa, fb)
    prep = _prepare(fa, fb, nu_, dt)
    sub = prep.rows(idx)
    out = np.empty((len(idx), prep.m), dtype=dt)
    _run(sub, out, backend=backend, block=None, progress=False, label="cost rows")
    return out


def _check_frames(frames: npt.ArrayLike, n: int, what: str) -> npt.NDArray[np.intp]:
    arr = np.asarray(frames)
    if arr.ndim != 1:
        raise ShapeError(f"{what} must be a 1-D sequence of frame indices, got shape {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise ShapeError(f"{what} must be integer frame indices, got dtype {arr.dtype}")
    idx = arr.astype(np.intp)
    bad = idx[(idx < 0) | (idx >= n)]
    if bad.size:
        raise ShapeError(f"{what} must be frame indices in 0..{n - 1}, got {bad[:5].tolist()}")
    return idx


# -- per-group decomposition (the weight-fitting design matrix) --------------------------------
@dataclass(frozen=True, eq=False)
class RoleTerms:
    """Per-role-group distance terms of given frame pairs (rows of the fitting design matrix).

    ``cost(weights)`` equals :func:`cost_matrix` at those pairs:
    ``root + terms @ [weights.weight(g) for g in groups]``.

    Attributes
    ----------
    groups
        ``(G,)`` all role groups, :data:`stimuli.roles.ROLE_GROUPS` order.
    terms
        ``(n_pairs, G)`` per group the sum over its joints (both sides) of
        ``||log(q_jk^-1 q_ik)||^2 + nu ||omega_ik - omega_jk||^2``; 0 for groups neither
        motion has.
    root
        ``(n_pairs,)`` the unweighted root term ``||p_i0 - p_j0||^2 + nu ||v_i0 - v_j0||^2``.
    nu
        The velocity weight the terms were computed with.
    """

    groups: tuple[str, ...]
    terms: FloatArray
    root: FloatArray
    nu: float

    def weight_vector(self, weights: WeightSet) -> FloatArray:
        """``(G,)`` the weights of :attr:`groups`."""
        return np.array([weights.weight(g) for g in self.groups], dtype=np.float64)

    def cost(self, weights: WeightSet) -> FloatArray:
        """``(n_pairs,)`` the cost of each pair under ``weights`` (with this ``nu``)."""
        out: FloatArray = self.root + self.terms @ self.weight_vector(weights)
        return out


def _geodesic2(qa: FloatArray, qb: FloatArray) -> FloatArray:
    """Squared geodesic norm (radians^2), chord form (accurate for small angles)."""
    diff = np.sum((qa - qb) ** 2, axis=-1)
    summ = np.sum((qa + qb) ** 2, axis=-1)
    theta = 2.0 * np.arcsin(np.minimum(0.5 * np.sqrt(np.minimum(diff, summ)), 1.0))
    out: FloatArray = theta * theta
    return out


def role_terms(
    a: Motion,
    i_frames: npt.ArrayLike,
    b: Motion | None,
    j_frames: npt.ArrayLike,
    *,
    nu: float = 1.0,
    floor_aligned: bool = True,
) -> RoleTerms:
    """Per-role-group terms of the cost for the frame pairs ``(i_frames[n], j_frames[n])``.

    Parameters
    ----------
    a, b
        Motions A and B (``b=None``: A with itself), same frame rate.
    i_frames, j_frames
        ``(n_pairs,)`` 0-based frames of A and of B.
    nu
        The velocity weight.
    floor_aligned
        As for :func:`cost_matrix`.

    Returns
    -------
    RoleTerms
        ``terms`` ``(n_pairs, G)`` and ``root`` ``(n_pairs,)``, float64, such that
        ``cost_matrix(a, b, weights=w, nu=nu)[i, j] == root + terms @ w`` for every
        weight set ``w``.
    """
    b_ = a if b is None else b
    _check_pair(a, b_)
    nu_ = _check_nu(nu, OPTIMIZED)
    ii = _check_frames(i_frames, a.n_frames, "i_frames")
    jj = _check_frames(j_frames, b_.n_frames, "j_frames")
    if ii.shape != jj.shape:
        raise ShapeError(
            f"i_frames and j_frames must have the same length, got {ii.size} and {jj.size}"
        )

    def one(_: str) -> float:
        return 1.0

    fa = _features(a, floor_aligned, one, keep_zero=True)
    fb = fa if b_ is a else _features(b_, floor_aligned, one, keep_zero=True)
    fa, fb = _common(fa, fb)
    root = np.sum((fa.root_position[ii] - fb.root_position[jj]) ** 2, axis=-1)
    root = root + nu_ * np.sum((fa.root_velocity[ii] - fb.root_velocity[jj]) ** 2, axis=-1)
    per_joint = _geodesic2(fa.rotations[ii], fb.rotations[jj]) + nu_ * np.sum(
        (fa.angular_velocity[ii] - fb.angular_velocity[jj]) ** 2, axis=-1
    )  # (n_pairs, K)
    terms = np.zeros((ii.size, len(ROLE_GROUPS)))
    column = {g: c for c, g in enumerate(ROLE_GROUPS)}
    for k, group in enumerate(fa.groups):
        terms[:, column[group]] += per_joint[:, k]
    return RoleTerms(groups=ROLE_GROUPS, terms=terms, root=root, nu=nu_)
