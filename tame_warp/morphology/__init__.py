"""Bodies: the tree, sampling, mutation, validity, JSON and classifier features (pure numpy)."""

from .tree import Joint, Morphology, MorphologyError, Node, limb_basis

__all__ = ["Joint", "Morphology", "MorphologyError", "Node", "limb_basis"]
