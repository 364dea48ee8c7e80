"""Hand-made bodies shared by tests (independent of the sampler)."""

import numpy as np

from tame_warp.morphology import Joint, Morphology, Node
from tame_warp.morphology.tree import ARM_BASE_EXTENT, ARM_BASE_RADIUS


def walker(scenario: str = "2d") -> Morphology:
    """A 4-limb 2d body: a torso with two legs, one with a foot."""
    return Morphology(
        scenario,
        [
            Node(-1, np.array([0.5, 0.0, 0.0]), 0.05, 0.0, None),
            Node(0, np.array([0.0, 0.0, -0.4]), 0.05, 1.0, Joint("hinge_y", 50.0, 70.0)),
            Node(0, np.array([0.0, 0.0, -0.4]), 0.05, 0.0, Joint("hinge_y", 50.0, 70.0)),
            Node(1, np.array([0.3, 0.0, 0.0]), 0.04, 1.0, Joint("hinge_y", 40.0, 60.0)),
        ],
    )


def arm(scenario: str = "reach") -> Morphology:
    """A 3-link planar arm on the welded base (node 0, SPEC 2 "Arm base"), every link a z hinge."""
    return Morphology(
        scenario,
        [
            Node(-1, np.array(ARM_BASE_EXTENT), ARM_BASE_RADIUS, 0.0, None),
            Node(0, np.array([0.5, 0.0, 0.0]), 0.05, 1.0, Joint("hinge_z", 150.0, 75.0)),
            Node(1, np.array([0.5, 0.0, 0.0]), 0.05, 1.0, Joint("hinge_z", 150.0, 75.0)),
            Node(2, np.array([0.4, 0.0, 0.0]), 0.05, 1.0, Joint("hinge_z", 150.0, 75.0)),
        ],
    )


def lifo_order_ok(parents) -> bool:
    """Could a LIFO-stack expansion (SPEC 2 "Sampling") have numbered this tree? Pop a node, give
    it its children as the next consecutive indices, push them; the last pushed is popped next."""
    n = len(parents)
    kids = [[j for j in range(n) if parents[j] == i] for i in range(n)]
    stack, nxt = [0], 1
    while stack and nxt < n:
        i = stack.pop()
        if kids[i] != list(range(nxt, nxt + len(kids[i]))):
            return False
        nxt += len(kids[i])
        stack.extend(kids[i])
    return nxt == n
