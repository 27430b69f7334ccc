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
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from stimuli import quaternion as quat
from stimuli.errors import BvhError, UnknownJointError
from stimuli.motion import Motion
from stimuli.roles import Role, load_role_map, map_roles
from stimuli.skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, Skeleton

logger = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

CM_GUESS_THRESHOLD = 5.0
"""``unit=None``: a rest skeleton taller than this many file units is taken to be centimetres."""

_CHANNELS = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}
_CHANNEL_LIST = ", ".join(POSITION_CHANNELS + ROTATION_CHANNELS)
_NUMBER_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
_INT_RE = re.compile(r"\+?\d+\Z")
_NOT_NUMERIC_RE = re.compile(r"[^0-9eE+\-.\s]")
_FRAMES_RE = re.compile(r"\s*frames\s*:(.*)\Z", re.IGNORECASE)
_FRAME_TIME_RE = re.compile(r"\s*frame\s+time\s*:(.*)\Z", re.IGNORECASE)
_TEXT_RE = re.compile(r"[\s\ufeff]*hierarchy(?:\s|\Z)", re.IGNORECASE)
_NON_FINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}
_UNITS = {"cm": 0.01, "m": 1.0}
_FMT = ".12g"


# -- reading ---------------------------------------------------------------------------------


@dataclass
class _Lexer:
    """Whitespace tokens of ``lines`` with their 1-based line numbers."""

    lines: list[str]
    label: str
    row: int = 0  # number of lines consumed; the current tokens are from line ``row``
    toks: list[str] = field(default_factory=list)
    pos: int = 0

    def error(self, line: int | None, message: str) -> BvhError:
        return BvhError(message, path=self.label, line=line)

    def _fill(self) -> bool:
        while self.pos >= len(self.toks):
            if self.row >= len(self.lines):
                return False
            self.toks = self.lines[self.row].split()
            self.row += 1
            self.pos = 0
        return True

    def last_line(self) -> int:
        """The last line with content (where a truncated file ends)."""
        for k in range(len(self.lines), 0, -1):
            if self.lines[k - 1].strip():
                return k
        return max(len(self.lines), 1)

    def next(self, expected: str) -> tuple[str, int]:
        if not self._fill():
            raise self.error(self.last_line(), f"unexpected end of file, expected {expected}")
        tok = self.toks[self.pos]
        self.pos += 1
        return tok, self.row

    def keyword(self, word: str, expected: str | None = None) -> int:
        """Consume the keyword ``word`` (case-insensitive); its line."""
        what = expected or repr(word)
        tok, line = self.next(what)
        if tok.lower() != word.lower():
            raise self.error(line, f"expected {what}, found {tok!r}")
        return line

    def rest_of_line(self) -> list[str]:
        rest = self.toks[self.pos :]
        self.pos = len(self.toks)
        return rest

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        return _parse_float(tok, line, what, self)


def _parse_float(tok: str, line: int, what: str, lex: _Lexer) -> float:
    if tok.lower() in _NON_FINITE:
        raise lex.error(line, f"expected {what} (a finite number), found {tok!r}")
    if not _NUMBER_RE.match(tok):
        raise lex.error(line, f"expected {what} (a number), found {tok!r}")
    value = float(tok)
    if not np.isfinite(value):
        raise lex.error(line, f"expected {what} (a finite number), found {tok!r} (overflows)")
    return value


@dataclass
class _Hierarchy:
    names: list[str] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    offsets: list[tuple[float, float, float]] = field(default_factory=list)
    channels: list[tuple[str, ...]] = field(default_factory=list)
    lines: list[int] = field(default_factory=list)
    end_sites: list[tuple[int, tuple[float, float, float]]] = field(default_factory=list)


def _read_offset(lex: _Lexer, owner: str) -> tuple[float, float, float]:
    lex.keyword("OFFSET", f"'OFFSET' in {owner}")
    x = lex.number(f"the OFFSET x of {owner}")
    y = lex.number(f"the OFFSET y of {owner}")
    z = lex.number(f"the OFFSET z of {owner}")
    return (x, y, z)


def _read_channels(lex: _Lexer, owner: str) -> tuple[str, ...]:
    lex.keyword("CHANNELS", f"'CHANNELS' in {owner}")
    tok, line = lex.next(f"the channel count of {owner}")
    if not _INT_RE.match(tok) or int(tok) > 6:
        raise lex.error(line, f"expected the channel count of {owner} (0 to 6), found {tok!r}")
    out: list[str] = []
    for _ in range(int(tok)):
        name, line = lex.next(f"a channel name of {owner} ({_CHANNEL_LIST})")
        channel = _CHANNELS.get(name.lower())
        if channel is None:
            raise lex.error(
                line, f"expected a channel name of {owner} ({_CHANNEL_LIST}), found {name!r}"
            )
        if channel in out:
            raise lex.error(line, f"channel {channel!r} appears twice in {owner}")
        out.append(channel)
    return tuple(out)


def _read_name(lex: _Lexer, keyword: str, line: int) -> str:
    rest = lex.rest_of_line()
    if rest and rest[-1] == "{":
        lex.pos -= 1  # the brace opens the body
        rest = rest[:-1]
    if not rest or rest[0] == "{":
        raise lex.error(line, f"expected a joint name after {keyword!r}, found end of line")
    return " ".join(rest)


def _parse_hierarchy(lex: _Lexer) -> _Hierarchy:
    h = _Hierarchy()
    lex.keyword("HIERARCHY")
    line = lex.keyword("ROOT")
    stack: list[tuple[int, int]] = []  # (joint index, line of its name)

    def open_joint(keyword: str, line: int) -> None:
        name = _read_name(lex, keyword, line)
        if name in h.names:
            first = h.lines[h.names.index(name)]
            raise lex.error(line, f"duplicate joint name {name!r} (first defined on line {first})")
        owner = f"joint {name!r}"
        lex.keyword("{", f"'{{' opening {owner}")
        offset = _read_offset(lex, owner)
        channels = _read_channels(lex, owner)
        h.parents.append(stack[-1][0] if stack else -1)
        h.names.append(name)
        h.offsets.append(offset)
        h.channels.append(channels)
        h.lines.append(line)
        stack.append((len(h.names) - 1, line))

    open_joint("ROOT", line)
    while stack:
        k, opened = stack[-1]
        expected = f"'JOINT', 'End Site' or '}}' in joint {h.names[k]!r} (opened line {opened})"
        tok, line = lex.next(expected)
        word = tok.lower()
        if word == "joint":
            open_joint("JOINT", line)
        elif word == "end":
            lex.keyword("Site", "'Site' after 'End'")
            owner = f"the End Site of joint {h.names[k]!r}"
            lex.keyword("{", f"'{{' opening {owner}")
            offset = _read_offset(lex, owner)
            lex.keyword("}", f"'}}' closing {owner}")
            h.end_sites.append((k, offset))
        elif tok == "}":
            stack.pop()
        else:
            raise lex.error(line, f"expected {expected}, found {tok!r}")
    line = lex.keyword("MOTION", "'MOTION' after the hierarchy")
    rest = lex.rest_of_line()
    if rest:
        raise lex.error(line, f"expected end of line after 'MOTION', found {rest[0]!r}")
    return h


def _header_value(lex: _Lexer, pattern: re.Pattern[str], what: str) -> tuple[str, int]:
    while lex.row < len(lex.lines) and not lex.lines[lex.row].strip():
        lex.row += 1
    if lex.row >= len(lex.lines):
        raise lex.error(lex.last_line(), f"unexpected end of file, expected {what!r}")
    text = lex.lines[lex.row]
    lex.row += 1
    m = pattern.match(text)
    if m is None:
        found = text.split()[0]
        raise lex.error(lex.row, f"expected {what!r}, found {found!r}")
    return m.group(1).strip(), lex.row


def _locate_bad_value(lex: _Lexer, rows: list[tuple[int, list[str]]]) -> BvhError:
    for line, toks in rows:
        for col, tok in enumerate(toks, start=1):
            if tok.lower() in _NON_FINITE:
                return lex.error(line, f"expected a finite number (value {col}), found {tok!r}")
            if not _NUMBER_RE.match(tok):
                return lex.error(line, f"expected a number (value {col}), found {tok!r}")
            if not np.isfinite(float(tok)):
                return lex.error(line, f"expected a finite number (value {col}), found {tok!r}")
    return lex.error(None, "a frame value could not be read as a number")  # pragma: no cover


def _parse_motion(lex: _Lexer, n_channels: int) -> tuple[FloatArray, float]:
    count_text, frames_line = _header_value(lex, _FRAMES_RE, "Frames: <count>")
    if not _INT_RE.match(count_text) or int(count_text) < 1:
        raise lex.error(frames_line, f"expected a positive frame count, found {count_text!r}")
    n_frames = int(count_text)
    time_text, time_line = _header_value(lex, _FRAME_TIME_RE, "Frame Time: <seconds>")
    if not _NUMBER_RE.match(time_text) or not 0.0 < float(time_text) < np.inf:
        raise lex.error(
            time_line, f"expected a positive frame time in seconds, found {time_text!r}"
        )
    fps = 1.0 / float(time_text)
    nearest = round(fps)
    if nearest >= 1 and abs(fps - nearest) <= 1e-4 * nearest:
        fps = float(nearest)

    rows: list[tuple[int, list[str]]] = []
    for index in range(lex.row, len(lex.lines)):
        toks = lex.lines[index].split()
        if not toks:
            continue
        line = index + 1
        if len(rows) == n_frames:
            raise lex.error(
                line,
                f"expected {n_frames} frame rows (Frames: on line {frames_line}), found "
                f"another row",
            )
        if len(toks) != n_channels:
            raise lex.error(
                line,
                f"expected {n_channels} values, found {len(toks)} "
                f"(one per channel of the hierarchy)",
            )
        rows.append((line, toks))
    if len(rows) < n_frames:
        raise lex.error(
            lex.last_line(),
            f"unexpected end of file: expected {n_frames} frame rows (Frames: on line "
            f"{frames_line}), found {len(rows)}",
        )
    body = "\n".join(lex.lines[lex.row :])
    flat = [tok for _, toks in rows for tok in toks]
    if _NOT_NUMERIC_RE.search(body):
        raise _locate_bad_value(lex, rows)
    try:
        values = np.array(list(map(float, flat)), dtype=np.float64)  # 2.5x np.array(str)
    except ValueError:
        raise _locate_bad_value(lex, rows) from None
    if not np.all(np.isfinite(values)):
        raise _locate_bad_value(lex, rows)
    return values.reshape(n_frames, n_channels), fps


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
                f"cannot read the file ({reason}); text to parse must start with 'HIERARCHY'",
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


def _rotation_layout(channels: tuple[str, ...]) -> tuple[list[int], str]:
    cols = [i for i, c in enumerate(channels) if c in ROTATION_CHANNELS]
    return cols, "".join(channels[i][0] for i in cols)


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
        :func:`stimuli.roles.load_role_map`); other joints map by the built-in name schemes.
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
        matching the rows, duplicate joint names, non-positive frame time) and a bad
        ``unit``. The message names the file and line and what was expected versus found.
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
    values, fps = _parse_motion(lex, n_channels)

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
    roles = _roles(skeleton.names, role_map)
    return Motion(
        skeleton=skeleton,
        translations=translations,
        rotations=rotations,
        fps=fps,
        name=stem if name is None else name,
        up_axis="y",
        unit_m=unit_m,
        roles=roles,
    )


def _roles(
    names: tuple[str, ...], role_map: Mapping[str, str] | str | os.PathLike[str] | None
) -> dict[str, Role]:
    if role_map is None:
        return {}
    where = ""
    if isinstance(role_map, str | os.PathLike):
        where = f"{role_map}: "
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
        return map_roles(names, mapping)
    except UnknownJointError as exc:
        raise UnknownJointError(f"{where}{exc}") from None


# -- writing ---------------------------------------------------------------------------------


def _complete_order(axes: str) -> str:
    return axes + "".join(a for a in "XYZ" if a not in axes)


def _nearest_previous(candidates: FloatArray) -> FloatArray:
    """Per frame the candidate triple nearest the previous frame's, unwrapped by 360.

    ``candidates`` is ``(N, M, K, 3)`` degrees: ``K`` equivalent triples for ``M`` joints.
    Frame 0 takes candidate 0 as it is. Returns ``(N, M, 3)``.
    """
    n, m = candidates.shape[:2]
    out = np.empty((n, m, 3))
    if n == 0:
        return out
    out[0] = candidates[0, :, 0]
    rows = np.arange(m)
    prev = out[0]
    for i in range(1, n):
        c = candidates[i]
        unwrapped = c + 360.0 * np.round((prev[:, None, :] - c) / 360.0)
        dist = np.sum((unwrapped - prev[:, None, :]) ** 2, axis=-1)
        prev = unwrapped[rows, np.argmin(dist, axis=1)]
        out[i] = prev
    return out


def euler_channels(motion: Motion) -> list[FloatArray]:
    """The rotation-channel values save_bvh writes, per joint ``(N, R_k)`` degrees.

    ``R_k`` is the number of rotation channels of joint ``k`` (in channel order). Joints
    whose ``Skeleton.euler_styles`` entry is ``"canonical"`` get
    :func:`~stimuli.quaternion.to_euler`'s angles; the others (all joints when the skeleton
    records no styles) get, per frame, whichever of the two equivalent Tait-Bryan triples
    ``(a, b, c)`` and ``(a + 180, 180 - b, c + 180)``, each unwrapped by multiples of 360,
    lies nearest the previous frame's (sum of squared differences), frame 0 canonical.
    Within 1e-7 rad of gimbal lock the third angle is 0, as in :mod:`scipy`.
    """
    sk = motion.skeleton
    out: list[FloatArray] = []
    continuous: list[tuple[int, FloatArray]] = []
    for k, channels in enumerate(sk.channels):
        _, axes = _rotation_layout(channels)
        if not axes:
            out.append(np.zeros((motion.n_frames, 0)))
            continue
        base = np.degrees(quat.to_euler(motion.rotations[:, k], _complete_order(axes)))
        out.append(base[:, : len(axes)])
        style = sk.euler_styles[k] if sk.euler_styles else "continuous"
        if style == "continuous":
            if len(axes) == 3:
                alt = base + np.array([180.0, 0.0, 180.0])
                alt[:, 1] = 180.0 - base[:, 1]
                cands = np.stack([base, alt], axis=1)
            else:
                cands = np.zeros((motion.n_frames, 1, 3))
                cands[:, 0, : len(axes)] = base[:, : len(axes)]
            continuous.append((k, cands))
    for n_cands in (1, 2):
        group = [(k, c) for k, c in continuous if c.shape[1] == n_cands]
        if group:
            chosen = _nearest_previous(np.stack([c for _, c in group], axis=1))
            for g, (k, _) in enumerate(group):
                out[k] = chosen[:, g, : out[k].shape[1]]
    return out


def _dfs_order(sk: Skeleton) -> list[tuple[str, int, int]]:
    """Events ("open" | "site" | "close", index, depth) of the BVH hierarchy text."""
    children: dict[int, list[int]] = {k: [] for k in range(sk.n_joints)}
    for k, parent in enumerate(sk.parents):
        if parent >= 0:
            children[parent].append(k)
    sites: dict[int, list[int]] = {k: [] for k in range(sk.n_joints)}
    for e, (parent, _) in enumerate(sk.end_sites):
        sites[parent].append(e)
    events: list[tuple[str, int, int]] = []
    stack: list[tuple[str, int, int]] = [("open", 0, 0)]
    while stack:
        kind, k, depth = stack.pop()
        events.append((kind, k, depth))
        if kind == "open":
            stack.append(("close", k, depth))
            stack.extend(("site", e, depth + 1) for e in reversed(sites[k]))
            stack.extend(("open", c, depth + 1) for c in reversed(children[k]))
    return events


def save_bvh(motion: Motion, path: str | os.PathLike[str] | None = None) -> str:
    """Write ``motion`` as BVH text in its skeleton's channel layout and length unit.

    Parameters
    ----------
    motion
        The motion. Lengths are written in file units (metres / ``motion.unit_m``);
        rotations as the Euler channels of each joint (see :func:`euler_channels` for which
        of the equivalent angle triples is written); ``Frame Time`` is ``1 / fps``. Numbers
        have 12 significant digits (``format(x, ".12g")``: 5e-10 degrees or better below
        1000 degrees; the files stay free of conversion noise).
    path
        Where to write the file (UTF-8, ``\\n`` line ends); ``None`` only returns the text.

    Returns
    -------
    str
        The BVH text. Joints are written depth first (the order :func:`load_bvh` reads back),
        each joint's End Sites after its child joints.

    Notes
    -----
    A joint's translation is only stored where it has position channels; elsewhere the file
    holds its OFFSET, and a warning is logged if the motion's translations differ from it.
    """
    sk = motion.skeleton
    unit = motion.unit_m
    n = motion.n_frames

    def fmt3(v: npt.ArrayLike) -> str:
        return " ".join(format(float(x) / unit, _FMT) for x in np.asarray(v))

    euler = euler_channels(motion)
    lines = ["HIERARCHY"]
    columns: list[FloatArray] = []
    lossy: list[str] = []
    for kind, k, depth in _dfs_order(sk):
        ind = "\t" * depth
        if kind == "site":
            _, offset = sk.end_sites[k]
            lines += [f"{ind}End Site", f"{ind}{{", f"{ind}\tOFFSET {fmt3(offset)}", f"{ind}}}"]
            continue
        if kind == "close":
            lines.append(f"{ind}}}")
            continue
        channels = sk.channels[k]
        keyword = "ROOT" if k == 0 else "JOINT"
        lines += [f"{ind}{keyword} {sk.names[k]}", f"{ind}{{"]
        lines.append(f"{ind}\tOFFSET {fmt3(sk.offsets[k])}")
        lines.append(f"{ind}\tCHANNELS {len(channels)} {' '.join(channels)}".rstrip())
        stored = np.zeros(3, dtype=bool)
        r = 0
        for c in channels:
            if c in POSITION_CHANNELS:
                axis = "XYZ".index(c[0])
                stored[axis] = True
                columns.append(motion.translations[:, k, axis] / unit)
            else:
                columns.append(euler[k][:, r])
                r += 1
        free = motion.translations[:, k, ~stored] - sk.offsets[k, ~stored]
        if free.size and not np.allclose(free, 0.0, rtol=0.0, atol=1e-9):
            lossy.append(sk.names[k])
    if lossy:
        logger.warning(
            "save_bvh %r: joints %s move away from their OFFSET without position channels; "
            "the file keeps only the OFFSET",
            motion.name,
            lossy,
        )
    values = np.stack(columns, axis=1) if columns else np.zeros((n, 0))
    lines += ["MOTION", f"Frames: {n}", f"Frame Time: {format(1.0 / motion.fps, _FMT)}"]
    row = " ".join(["{:" + _FMT + "}"] * values.shape[1])
    lines += [row.format(*v) for v in values.tolist()]
    text = "\n".join(lines) + "\n"
    if path is not None:
        Path(path).write_text(text, encoding="utf-8", newline="\n")
    return text
