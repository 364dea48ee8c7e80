"""Bodies: the tree, sampling, mutation, validity, JSON and classifier features (pure numpy).

See docs/morphology.md for the JSON contract and the rules.
"""

from .features import adjacency, feature_dim, flat_dim, flat_features, joint_bodies, limb_dim, line_graph
from .io import load_json, save_json
from .mutation import mutate, mutate_tracked
from .predefined import cheetah, reacher
from .ranges import check_ranges, parse_body
from .sampling import sample
from .tree import Joint, Morphology, MorphologyError, Node, limb_basis
from .validity import are_valid, first_violation, is_valid, limb_is_valid, segment_distance

__all__ = [
    "adjacency",
    "Joint",
    "Morphology",
    "MorphologyError",
    "Node",
    "are_valid",
    "check_ranges",
    "cheetah",
    "feature_dim",
    "first_violation",
    "flat_dim",
    "flat_features",
    "is_valid",
    "joint_bodies",
    "limb_basis",
    "limb_dim",
    "limb_is_valid",
    "line_graph",
    "load_json",
    "mutate",
    "mutate_tracked",
    "parse_body",
    "reacher",
    "sample",
    "save_json",
    "segment_distance",
]
