"""Motion data and the Lee et al. transition cost: BVH I/O, roles, cost matrices, search.

The public API (SPEC §7); everything else is importable from its module.
"""

from stimuli.bvh import load_bvh, save_bvh
from stimuli.clips import Blend, clip_cut_frame, egregious_clip, example_walk, make_clip
from stimuli.cost import cost_matrix, frame_features, role_terms
from stimuli.errors import (
    BvhError,
    SearchError,
    ShapeError,
    StimuliError,
    UnknownJointError,
    UnmappedRolesError,
    WeightsError,
)
from stimuli.images import cost_matrix_image
from stimuli.library import load_library
from stimuli.library_search import library_transitions
from stimuli.motion import Motion
from stimuli.player_data import player_clip, validate_player_clip
from stimuli.proposals import propose_candidates
from stimuli.render import render_cut, render_frames
from stimuli.reproduce import reproduce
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
from stimuli.stimulus_pairs import instruction_examples, stimulus_pair, write_stimulus_set
from stimuli.synthetic import SYNTHETIC_SKELETON, synthetic_motion, synthetic_skeleton
from stimuli.weights import OPTIMIZED, ORIGINAL, WeightSet

__all__ = [
    "OPTIMIZED",
    "ORIGINAL",
    "SYNTHETIC_SKELETON",
    "Blend",
    "BvhError",
    "Motion",
    "Role",
    "SearchError",
    "ShapeError",
    "Skeleton",
    "StimuliError",
    "Transition",
    "UnknownJointError",
    "UnmappedRolesError",
    "WeightSet",
    "WeightsError",
    "admissible_mask",
    "best_local_minima",
    "clip_cut_frame",
    "cost_matrix",
    "cost_matrix_image",
    "egregious_clip",
    "example_walk",
    "frame_features",
    "instruction_examples",
    "library_transitions",
    "load_bvh",
    "load_library",
    "make_clip",
    "map_roles",
    "optimal_transition",
    "player_clip",
    "propose_candidates",
    "render_cut",
    "render_frames",
    "reproduce",
    "resample",
    "role_of",
    "role_terms",
    "save_bvh",
    "stimulus_pair",
    "synthetic_motion",
    "synthetic_skeleton",
    "unmapped_joints",
    "validate_player_clip",
    "worst_transition",
    "write_stimulus_set",
]
