"""Motion data and the Lee et al. transition cost: BVH I/O, roles, cost matrices, search.

The public API (SPEC §7); everything else is importable from its module.
"""

from stimuli.bvh import load_bvh, save_bvh
from stimuli.cost import cost_matrix, frame_features, role_terms
from stimuli.errors import (
    BvhError,
    SearchError,
    ShapeError,
    StimuliError,
    UnknownJointError,
    WeightsError,
)
from stimuli.images import cost_matrix_image
from stimuli.motion import Motion
from stimuli.resample import resample
from stimuli.roles import Role, map_roles, role_of, unmapped_joints
from stimuli.search import (
    Transition,
    admissible_mask,
    best_local_minima,
    optimal_transition,
    worst_transition,
)
from stimuli.skeleton import Skeleton
from stimuli.weights import OPTIMIZED, ORIGINAL, WeightSet

__all__ = [
    "OPTIMIZED",
    "ORIGINAL",
    "BvhError",
    "Motion",
    "Role",
    "SearchError",
    "ShapeError",
    "Skeleton",
    "StimuliError",
    "Transition",
    "UnknownJointError",
    "WeightSet",
    "WeightsError",
    "admissible_mask",
    "best_local_minima",
    "cost_matrix",
    "cost_matrix_image",
    "frame_features",
    "load_bvh",
    "map_roles",
    "optimal_transition",
    "resample",
    "role_of",
    "role_terms",
    "save_bvh",
    "unmapped_joints",
    "worst_transition",
]
