"""Motion data and the Lee et al. transition cost: BVH I/O, roles, cost matrices, search.

The public API (SPEC §7); everything else is importable from its module.
"""

from stimuli.bvh import load_bvh, save_bvh
from stimuli.errors import BvhError, ShapeError, StimuliError, UnknownJointError
from stimuli.motion import Motion
from stimuli.resample import resample
from stimuli.roles import Role, map_roles, role_of, unmapped_joints
from stimuli.skeleton import Skeleton

__all__ = [
    "BvhError",
    "Motion",
    "Role",
    "ShapeError",
    "Skeleton",
    "StimuliError",
    "UnknownJointError",
    "load_bvh",
    "map_roles",
    "resample",
    "role_of",
    "save_bvh",
    "unmapped_joints",
]
