"""Semantic joint roles, so weight tables are defined by role and not by a file's joint names.

A role names the joint whose *local rotation* orients a body segment: ``HIP_L`` is the joint
that rotates the left thigh (Bandai ``UpperLeg_L``, CMU ``lThigh``, Mixamo ``LeftUpLeg``),
``SHOULDER_L`` the one that rotates the upper arm, ``CLAVICLE_L`` the collar bone.

Recognised naming schemes: the Bandai Namco Research Motiondataset, the CMU "DAZ-friendly" BVH
conversion, CMU ASF/AMC names, Mixamo (with or without the ``mixamorig:`` prefix), and common
generic names (``LeftUpLeg``, ``l_hip`` ...). Anything else maps by an explicit mapping
(:func:`load_role_map` reads a TOML/JSON table ``joint name -> role``). Joints that match no
rule are *unmapped*: they get weight 0 and :func:`unmapped_joints` lists them.
"""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Iterable, Mapping
from enum import StrEnum
from pathlib import Path

from stimuli.errors import UnknownJointError


class Role(StrEnum):
    """What a joint is, independent of the file's naming scheme."""

    PELVIS = "pelvis"
    SPINE = "spine"
    CHEST = "chest"
    NECK = "neck"
    HEAD = "head"
    CLAVICLE_L = "clavicle_l"
    CLAVICLE_R = "clavicle_r"
    SHOULDER_L = "shoulder_l"
    SHOULDER_R = "shoulder_r"
    ELBOW_L = "elbow_l"
    ELBOW_R = "elbow_r"
    WRIST_L = "wrist_l"
    WRIST_R = "wrist_r"
    HIP_L = "hip_l"
    HIP_R = "hip_r"
    KNEE_L = "knee_l"
    KNEE_R = "knee_r"
    ANKLE_L = "ankle_l"
    ANKLE_R = "ankle_r"
    TOE_L = "toe_l"
    TOE_R = "toe_r"
    FINGER_L = "finger_l"
    FINGER_R = "finger_r"
    EYE_L = "eye_l"
    EYE_R = "eye_r"

    @property
    def group(self) -> str:
        """The role with its side removed (``"hip"`` for both hips): one weight per group."""
        return self.value.removesuffix("_l").removesuffix("_r")

    @property
    def side(self) -> str | None:
        """``"l"``, ``"r"`` or ``None`` for midline joints."""
        if self.value.endswith("_l"):
            return "l"
        if self.value.endswith("_r"):
            return "r"
        return None


ROLE_GROUPS: tuple[str, ...] = tuple(dict.fromkeys(r.group for r in Role))
"""Every role group, midline first, in body order (``pelvis, spine, ..., eye``)."""

# Exact names (lower-cased, prefix stripped) -> role. Side-specific names are generated from
# templates with {s} = side marker below.
_MIDLINE: dict[str, Role] = {
    # Bandai / generic
    "hips": Role.PELVIS,
    "hip": Role.PELVIS,  # CMU DAZ: the root is "hip", the thighs are lThigh/rThigh
    "pelvis": Role.PELVIS,
    "spine": Role.SPINE,
    "spine1": Role.CHEST,
    "spine2": Role.CHEST,
    "lowerback": Role.SPINE,
    "upperback": Role.CHEST,
    "thorax": Role.CHEST,
    "abdomen": Role.SPINE,
    "chest": Role.CHEST,
    "upperchest": Role.CHEST,
    "neck": Role.NECK,
    "neck1": Role.NECK,
    "lowerneck": Role.NECK,
    "upperneck": Role.NECK,
    "head": Role.HEAD,
}

_SIDED: dict[str, str] = {
    # Bandai: Shoulder_L, UpperArm_L, LowerArm_L, Hand_L, UpperLeg_L, LowerLeg_L, Foot_L, Toes_L
    "shoulder{S}": "clavicle",
    "upperarm{S}": "shoulder",
    "lowerarm{S}": "elbow",
    "hand{S}": "wrist",
    "upperleg{S}": "hip",
    "lowerleg{S}": "knee",
    "foot{S}": "ankle",
    "toes{S}": "toe",
    "toe{S}": "toe",
    # CMU DAZ: lCollar lShldr lForeArm lHand lThigh lShin lFoot lButtock leftEye
    "{s}collar": "clavicle",
    "{s}shldr": "shoulder",
    "{s}forearm": "elbow",
    "{s}hand": "wrist",
    "{s}thigh": "hip",
    "{s}shin": "knee",
    "{s}foot": "ankle",
    "{s}toe": "toe",
    # CMU ASF: lclavicle lhumerus lradius lwrist lhand lfemur ltibia lfoot ltoes
    "{s}clavicle": "clavicle",
    "{s}humerus": "shoulder",
    "{s}radius": "elbow",
    "{s}wrist": "wrist",
    "{s}femur": "hip",
    "{s}tibia": "knee",
    "{s}toes": "toe",
    # Mixamo / generic: LeftShoulder LeftArm LeftForeArm LeftHand LeftUpLeg LeftLeg LeftFoot
    "{side}shoulder": "clavicle",
    "{side}arm": "shoulder",
    "{side}upperarm": "shoulder",
    "{side}forearm": "elbow",
    "{side}lowerarm": "elbow",
    "{side}hand": "wrist",
    "{side}upleg": "hip",
    "{side}upperleg": "hip",
    "{side}thigh": "hip",
    "{side}hip": "hip",
    "{side}leg": "knee",
    "{side}knee": "knee",
    "{side}shin": "knee",
    "{side}lowerleg": "knee",
    "{side}foot": "ankle",
    "{side}ankle": "ankle",
    "{side}toebase": "toe",
    "{side}toe": "toe",
    "{side}toes": "toe",
    "{side}eye": "eye",
    "{side}collar": "clavicle",
    "{side}clavicle": "clavicle",
    "{side}elbow": "elbow",
    "{side}wrist": "wrist",
    # snake case: l_hip, hip_l, l_knee ...
    "{s}hip": "hip",
    "{s}knee": "knee",
    "{s}ankle": "ankle",
    "{s}elbow": "elbow",
    "{s}shoulder": "shoulder",
    "hip{S}": "hip",
    "knee{S}": "knee",
    "ankle{S}": "ankle",
    "elbow{S}": "elbow",
    "wrist{S}": "wrist",
    "eye{S}": "eye",
}

_FINGER_RE = re.compile(
    r"^(?:(?P<side>left|right|l|r))?(?:hand)?(?:thumb|index|mid|middle|ring|pinky|finger)\d*"
    r"(?:(?P<suffix>l|r))?$"
)
_PREFIX_RE = re.compile(r"^(?:mixamorig\d*:|bip\d*\s*|.*:)", re.IGNORECASE)


def _build_table() -> dict[str, Role]:
    table = dict(_MIDLINE)
    for template, group in _SIDED.items():
        for side, s, big in (("left", "l", "l"), ("right", "r", "r")):
            key = template.format(side=side, s=s, S=big)
            table.setdefault(key, Role(f"{group}_{side[0]}"))
    return table


_TABLE = _build_table()


def _normalise(name: str) -> str:
    return re.sub(r"[\s_.\-]", "", _PREFIX_RE.sub("", name)).lower()


def role_of(name: str) -> Role | None:
    """The role of a joint name under the built-in naming schemes, or ``None`` if unknown.

    Examples
    --------
    >>> role_of("UpperLeg_L"), role_of("lThigh"), role_of("mixamorig:LeftUpLeg")
    (<Role.HIP_L: 'hip_l'>, <Role.HIP_L: 'hip_l'>, <Role.HIP_L: 'hip_l'>)
    """
    key = _normalise(name)
    if key in _TABLE:
        return _TABLE[key]
    m = _FINGER_RE.match(key)
    if m and (m.group("side") or m.group("suffix")):
        side = (m.group("side") or m.group("suffix"))[0]
        return Role(f"finger_{side}")
    return None


def map_roles(
    names: Iterable[str], mapping: Mapping[str, str | Role] | None = None
) -> dict[str, Role]:
    """Roles of the joints ``names``: explicit ``mapping`` first, then the built-in schemes.

    Each role is given to at most one joint (the first in ``names`` order, i.e. nearest the
    root), except ``finger_*`` and ``spine``-like chains, where later joints stay unmapped.
    Unknown roles in ``mapping`` raise :class:`UnknownJointError`.
    """
    explicit: dict[str, Role] = {}
    for joint, given in (mapping or {}).items():
        try:
            explicit[joint] = Role(given)
        except ValueError:
            raise UnknownJointError(
                f"mapping gives joint {joint!r} the unknown role {given!r}; "
                f"roles are {[r.value for r in Role]}"
            ) from None
    out: dict[str, Role] = {}
    taken: set[Role] = set()
    names = list(names)
    for joint in names:
        role = explicit[joint] if joint in explicit else role_of(joint)
        if role is None:
            continue
        if role in taken and role.group != "finger":
            continue
        out[joint] = role
        taken.add(role)
    return out


def unmapped_joints(names: Iterable[str], roles: Mapping[str, Role]) -> list[str]:
    """The joints of ``names`` without a role (they get weight 0 in every cost)."""
    return [n for n in names if n not in roles]


def load_role_map(path: str | Path) -> dict[str, str]:
    """Read an explicit ``joint name -> role`` mapping from a TOML or JSON file.

    TOML: a ``[roles]`` table (or top-level keys) ``"MyLeftThigh" = "hip_l"``.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8")
    data: object
    if p.suffix.lower() == ".json":
        data = json.loads(text)
    else:
        data = tomllib.loads(text)
    if isinstance(data, dict) and isinstance(data.get("roles"), dict):
        data = data["roles"]
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in data.items()
    ):
        raise UnknownJointError(f"{p}: expected a table of joint name = role strings")
    return {str(k): str(v) for k, v in data.items()}
