"""BVH (Biovision Hierarchy) reading and writing.

:func:`load_bvh` is a strict reader: any malformed input raises :class:`~stimuli.errors.BvhError`
naming the file, the line and what was expected versus found, and never another exception.
:func:`save_bvh` writes a motion back in its original channel layout and length unit.

Conventions
-----------
* Any channel order per joint, and any subset of the six channels on any joint. Position
  channels **replace** the joint's OFFSET (component by component), on the root and on
  every other joint. The Bandai files carry the absolute hip position in ``Hips``' position
  channels and every other joint's OFFSET again in its own; adding instead would double
  every bone.
* Rotation channels are intrinsic Euler angles in degrees, in channel order:
  ``Zrotation Xrotation Yrotation`` is ``R = Rz(a) @ Rx(b) @ Ry(c)``, order ``"ZXY"`` of
  :func:`stimuli.quaternion.from_euler`. One or two rotation channels compose the same way.
* ``Frame Time`` gives ``fps = 1 / frame_time``, rounded to the nearest integer when within
  1e-4 relative of it (0.0333333 -> 30.0, 0.008333 -> 120.0).
* Keywords (``HIERARCHY``, ``ROOT``, ``JOINT``, ``End Site``, ``OFFSET``, ``CHANNELS``,
  ``MOTION``, ``Frames:``, ``Frame Time:``) and channel names are matched case-insensitively;
  tokens are separated by any whitespace (tabs, CRLF or CR line ends). A joint name is the
  rest of its ``ROOT``/``JOINT`` line, so names with spaces (``Bip01 L Thigh``) work.
* The file must have at least one frame and one channel. Blank lines between frame rows are
  ignored. The world is taken to be Y-up (``Motion.up_axis == "y"``).
* Bounds, so a small file cannot ask for unbounded work: ``Frame Time`` between
  :data:`MIN_FRAME_TIME_S` and :data:`MAX_FRAME_TIME_S`, at most
  :data:`stimuli.motion.MAX_FRAMES` frames, |OFFSET| and |position| values up to
  :data:`MAX_POSITION` file units, |rotation| values up to :data:`MAX_ANGLE_DEG` degrees.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from stimuli import quaternion as quat
from stimuli.bvh.parse import (
    _TEXT_RE,
    _UNITS,
    CM_GUESS_THRESHOLD,
    MAX_ANGLE_DEG,
    MAX_FRAME_TIME_S,
    MAX_POSITION,
    MIN_FRAME_TIME_S,
    FloatArray,
    _check_magnitudes,
    _Hierarchy,
    _Lexer,
    _parse_hierarchy,
    _parse_motion,
    _rotation_layout,
)
from stimuli.bvh.write import euler_channels, save_bvh
from stimuli.errors import BvhError, UnknownJointError
from stimuli.motion import Motion
from stimuli.roles import load_role_map
from stimuli.skeleton import POSITION_CHANNELS, Skeleton
from stimuli.skeleton_roles import RoleAssignment, assign_roles

__all__ = [
    "MAX_ANGLE_DEG",
    "MAX_FRAME_TIME_S",
    "MAX_POSITION",
    "MIN_FRAME_TIME_S",
    "euler_channels",
    "load_bvh",
    "save_bvh",
]
logger = logging.getLogger(__name__)


def _read_source(source: str | os.PathLike[str]) -> tuple[str, str, str]:
    """(text, label for messages, default motion name)."""
    if isinstance(source, str) and (
        _TEXT_RE.match(source) or "\n" in source or "\r" in source or not source.strip()
    ):
        text = source
        label, stem = "<string>", ""
    elif isinstance(source, str | os.PathLike):
        path = Path(source)
        label, stem = str(source), path.stem
        try:
            data = path.read_bytes()
        except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
            reason = getattr(exc, "strerror", None) or str(exc)
            raise BvhError(
                f"cannot read the file ({reason})",
                path=label,
            ) from exc
        nul = data.find(b"\x00")
        if nul >= 0:
            line = data.count(b"\n", 0, nul) + 1
            raise BvhError(
                "expected BVH text, found binary data (a NUL byte)", path=label, line=line
            )
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            line = data.count(b"\n", 0, exc.start) + 1
            raise BvhError(
                f"expected UTF-8 text, found the byte 0x{data[exc.start]:02x}",
                path=label,
                line=line,
            ) from None
    else:
        raise TypeError(f"source must be a path or BVH text, got {type(source).__name__}")
    nul = text.find("\x00")
    if nul >= 0:
        line = text.count("\n", 0, nul) + 1
        raise BvhError("expected BVH text, found binary data (a NUL byte)", path=label, line=line)
    return text.removeprefix("\ufeff"), label, stem


def _unit_m(unit: str | float | None, points: FloatArray, label: str) -> float:
    if unit is None:
        with np.errstate(over="ignore", invalid="ignore"):
            extent = float(np.max(points.max(axis=0) - points.min(axis=0)))
        return 0.01 if extent > CM_GUESS_THRESHOLD else 1.0
    if isinstance(unit, str):
        if unit in _UNITS:
            return _UNITS[unit]
    elif isinstance(unit, int | float) and not isinstance(unit, bool):
        value = float(unit)
        if np.isfinite(value) and value > 0.0:
            return value
    raise BvhError(
        f"unit must be None (guess), 'cm', 'm' or a positive number of metres per file unit, "
        f"got {unit!r}",
        path=label,
    )


def _rest_points(h: _Hierarchy) -> FloatArray:
    """Rest positions (file units) of every joint and end site, root offset included."""
    with np.errstate(over="ignore", invalid="ignore"):
        offsets = np.asarray(h.offsets, dtype=np.float64)
        pos = offsets.copy()
        for k, parent in enumerate(h.parents):
            if parent >= 0:
                pos[k] = pos[parent] + offsets[k]
        sites = [pos[p] + np.asarray(o) for p, o in h.end_sites]
    return np.concatenate([pos, np.asarray(sites).reshape(-1, 3)])


def _is_canonical(angles_deg: FloatArray) -> bool:
    """Whether a joint's file angles lie where :func:`stimuli.quaternion.to_euler` puts them."""
    if angles_deg.shape[1] == 0:
        return True
    ok = bool(np.all(np.abs(angles_deg) <= 180.0))
    if angles_deg.shape[1] >= 2:
        ok = ok and bool(np.all(np.abs(angles_deg[:, 1]) <= 90.0))
    return ok


def load_bvh(
    source: str | os.PathLike[str],
    *,
    unit: str | float | None = None,
    role_map: Mapping[str, str] | str | os.PathLike[str] | None = None,
    name: str | None = None,
) -> Motion:
    """Read a BVH file (or BVH text) into a :class:`~stimuli.motion.Motion`.

    Parameters
    ----------
    source
        A path, or the BVH text itself. A ``str`` is taken as text when it starts with
        ``HIERARCHY`` after whitespace (or contains a line break, or is blank); otherwise
        as a path.
    unit
        The file's length unit (BVH does not record one): ``"cm"``, ``"m"``, or a float, the
        metres per file unit. ``None`` guesses: a rest skeleton (joint and end-site positions
        from the OFFSETs) whose bounding box's largest side exceeds ``CM_GUESS_THRESHOLD``
        (5) file units is taken to be centimetres, anything smaller metres. The Bandai files
        (hips at 94 units) come out as centimetres, the CMU conversion (1.7 units tall) as
        metres. The result is recorded in ``Motion.unit_m``.
    role_map
        Explicit ``joint name -> role`` overrides (a mapping, or a TOML/JSON file read by
        :func:`stimuli.roles.load_role_map`); they override everything. Other joints get their
        roles from the hierarchy, names as hints (:func:`stimuli.skeleton_roles.assign_roles`).
    name
        The motion's name; default the file's stem (``""`` for text).

    Returns
    -------
    Motion
        ``N`` frames (the ``Frames:`` count) at ``fps = 1 / Frame Time`` (rounded to an
        integer when within 1e-4 relative), ``translations`` ``(N, J, 3)`` metres (OFFSET,
        with position channels replacing components), ``rotations`` ``(N, J, 4)`` wxyz.

    Raises
    ------
    BvhError
        For every malformed input (unreadable, binary or non-UTF-8 data, missing or unknown
        keywords, bad, non-finite or missing numbers, wrong row lengths, frame count not
        matching the rows, duplicate joint names, a frame time, frame count or value beyond
        the bounds above) and a bad ``unit``. The message names the file and line and what
        was expected versus found.
    UnknownJointError
        When ``role_map`` gives a role that does not exist, or its file is malformed.
    """
    text, label, stem = _read_source(source)
    if not text.strip():
        raise BvhError("empty file, expected 'HIERARCHY'", path=label)
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    lex = _Lexer(lines, label)
    h = _parse_hierarchy(lex)
    n_channels = sum(len(c) for c in h.channels)
    if n_channels == 0:
        raise BvhError("expected at least one channel in the hierarchy, found none", path=label)
    values, fps, row_lines = _parse_motion(lex, n_channels)
    _check_magnitudes(lex, values, h.channels, row_lines)

    unit_m = _unit_m(unit, _rest_points(h), label)
    n = values.shape[0]
    j = len(h.names)
    offsets = np.asarray(h.offsets, dtype=np.float64)
    translations = np.broadcast_to(offsets, (n, j, 3)).copy()
    rotations = quat.identity((n, j))
    styles: list[str] = []
    col = 0
    for k, channels in enumerate(h.channels):
        block = values[:, col : col + len(channels)]
        for i, c in enumerate(channels):
            if c in POSITION_CHANNELS:
                translations[:, k, "XYZ".index(c[0])] = block[:, i]
        rot_cols, axes = _rotation_layout(channels)
        angles = block[:, rot_cols]
        styles.append("canonical" if _is_canonical(angles) else "continuous")
        if len(axes) == 3:
            rotations[:, k] = quat.from_euler(np.radians(angles), axes)
        else:
            for i, axis in enumerate(axes):
                e = np.zeros(3)
                e["XYZ".index(axis)] = 1.0
                step = quat.from_axis_angle(e, np.radians(angles[:, i]))
                rotations[:, k] = quat.multiply(rotations[:, k], step)
        col += len(channels)
    with np.errstate(over="ignore", invalid="ignore"):
        translations *= unit_m
        offsets_m = offsets * unit_m
        site_offsets = np.asarray([o for _, o in h.end_sites], dtype=np.float64) * unit_m
    sites = tuple(
        (p, (float(o[0]), float(o[1]), float(o[2])))
        for (p, _), o in zip(h.end_sites, site_offsets, strict=True)
    )
    if not (
        np.all(np.isfinite(translations))
        and np.all(np.isfinite(offsets_m))
        and np.all(np.isfinite(site_offsets))
        and np.all(np.isfinite(rotations))
    ):
        raise BvhError(f"lengths overflow when scaled by unit_m = {unit_m:g}", path=label)

    skeleton = Skeleton(
        names=tuple(h.names),
        parents=tuple(h.parents),
        offsets=offsets_m,
        channels=tuple(h.channels),
        end_sites=sites,
        euler_styles=tuple(styles),
    )
    found = _roles(skeleton, role_map)
    return Motion(
        skeleton=skeleton,
        translations=translations,
        rotations=rotations,
        fps=fps,
        name=stem if name is None else name,
        up_axis="y",
        unit_m=unit_m,
        roles=found.roles if found is not None else {},
        role_notes=found.notes if found is not None else (),
    )


def _roles(
    skeleton: Skeleton, role_map: Mapping[str, str] | str | os.PathLike[str] | None
) -> RoleAssignment | None:
    """The roles under an explicit ``role_map``; ``None`` leaves them to :class:`Motion`."""
    if role_map is None:
        return None
    names = skeleton.names
    label = "mapping"
    where = ""
    if isinstance(role_map, str | os.PathLike):
        where = f"{role_map}: "
        label = "mapping file"
        try:
            mapping: Mapping[str, str] = load_role_map(Path(role_map))
        except UnknownJointError:
            raise
        except ValueError as exc:  # TOML / JSON syntax
            raise UnknownJointError(f"{where}cannot read the role map: {exc}") from exc
    else:
        mapping = role_map
    missing = sorted(set(mapping) - set(names))
    if missing:
        logger.warning("%srole map names joints the skeleton lacks: %s", where, missing)
    try:
        return assign_roles(skeleton, mapping, mapping_label=label)
    except UnknownJointError as exc:
        raise UnknownJointError(f"{where}{exc}") from None
