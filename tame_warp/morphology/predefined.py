"""Hand-designed bodies: the half-cheetah (scenario cheetah) and a Gym-reacher-like arm (reach, push).

Both are the paper's "Human" baselines (SPEC sections 5 and 7) and pass `check_ranges` and
`validity.is_valid` for their scenarios (the cheetah with its head/front-thigh pair exempt).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..scenarios import Scenario, default_scenario
from .tree import ARM_BASE_EXTENT, ARM_BASE_RADIUS, Joint, Morphology, MorphologyError, Node

_R = 0.046  # DM Control cheetah capsule radius


def cheetah() -> Morphology:
    """A half-cheetah after DM Control's ``cheetah.xml`` (= Gym ``half_cheetah``), in the 2d frame.

    Node 0 torso along x (DM's -0.5..0.5, here 0..1 since a root starts at the origin);
    1 head, rigidly fixed at the front end, pointing forward-up (DM: centre (.6, .1), axis-angle
    .87, half-length .15); 2-4 back thigh, shin, foot from the back end; 5-7 front thigh, shin,
    foot from the front end. Limb extents are DM's child-body offsets (thighs, shins) and capsule
    ends (feet, head). All hinges are hinge_y. Joint limits are the largest magnitude of DM's
    asymmetric ranges (bthigh -30..60 deg -> 60, bshin 45, bfoot -23..45 -> 45, fthigh -57..40 ->
    57, fshin -69..50 -> 69, ffoot 29 -> 30), clipped to the cheetah scenario's [30, 100]; gears
    120/90/60/120/60/30 clipped to the integer range [50, 109]. The fixed head's limit and gear are unused
    placeholders at the range minimum. Radius 0.046 everywhere. 8 nodes, 6 actuated joints.
    """

    def hinge(limit: float, gear: float) -> Joint:
        return Joint("hinge_y", limit, gear)

    spec = [
        # parent, extent (x, y, z), attachment, joint
        (-1, (1.0, 0.0, 0.0), 0.0, None),  # 0 torso
        (0, (0.215, 0.0, 0.197), 1.0, Joint("fixed", 30.0, 50.0)),  # 1 head
        (0, (0.16, 0.0, -0.25), 0.0, hinge(60.0, 109.0)),  # 2 back thigh
        (2, (-0.28, 0.0, -0.14), 1.0, hinge(45.0, 90.0)),  # 3 back shin
        (3, (0.06, 0.0, -0.19), 1.0, hinge(45.0, 60.0)),  # 4 back foot
        (0, (-0.14, 0.0, -0.24), 1.0, hinge(57.0, 109.0)),  # 5 front thigh
        (5, (0.13, 0.0, -0.18), 1.0, hinge(69.0, 60.0)),  # 6 front shin
        (6, (0.09, 0.0, -0.14), 1.0, hinge(30.0, 50.0)),  # 7 front foot
    ]
    return Morphology("cheetah", [Node(p, np.array(e, dtype=np.float64), _R, a, j) for p, e, a, j in spec])


def reacher(scenario: str = "reach") -> Morphology:
    """A Gym-reacher-like arm, scaled up: the welded base, then three links along x of 0.6, 0.6
    and 0.5 m.

    Gym's reacher has two links (0.1, 0.11 m) hinged to a fixed base; this one has three links
    reaching 1.7 m, the farthest reach goal (x 1.5, y 0.8) away. Node 0 is the arm base of every
    arm (SPEC 2 "Arm base"); links hinge about z, chained at attachment 1. Limits: 175 deg for
    link 1 (Gym's is unlimited; 175 is the range maximum) and 172 deg (Gym's 3.0 rad) for the
    others; gear 79 (Gym's 200, clipped to the integer range [70, 79]); radius 0.05. `scenario`
    is "reach" or "push" (same morphology ranges).
    """
    spec = [
        (0, 0.6, Joint("hinge_z", 175.0, 79.0)),
        (1, 0.6, Joint("hinge_z", 172.0, 79.0)),
        (2, 0.5, Joint("hinge_z", 172.0, 79.0)),
    ]
    base = Node(-1, np.array(ARM_BASE_EXTENT, dtype=np.float64), ARM_BASE_RADIUS, 0.0, None)
    return Morphology(scenario, [base] + [Node(p, np.array([x, 0.0, 0.0]), 0.05, 1.0, j) for p, x, j in spec])


def cheetah_release() -> Morphology:
    """The authors' release's half-cheetah (its ``morphology.predefined.cheetah``, the body of
    the paper's Human cheetah row), node for node in the release's order: torso 0.999 along x;
    head fixed at the front end; back thigh, shin, foot from the back end; front thigh, shin,
    foot from the front end. Symmetric limits 45/50/100/30/60/30 deg and gears 110/90/60/90/60/50
    (back thigh to front foot); radius 0.046 everywhere. The release's physics for it are the
    cheetah scenario's (total mass 14, friction 0.4, damping 3.75, stiffness 160, armature 0.1).
    It differs from `cheetah` (DM Control's geometry with DM's widest limits) in the limb
    extents, the limits and the two thigh gears (docs/evaluation.md measures what that costs).
    """

    def hinge(limit: float, gear: float) -> Joint:
        return Joint("hinge_y", limit, gear)

    spec = [
        (-1, (0.999, 0.0, 0.0), 0.0, None),
        (0, (0.1928, 0.0, 0.2298), 1.0, Joint("fixed", 0.0, 50.0)),
        (0, (0.17854, 0.0, -0.2285), 0.0, hinge(45.0, 110.0)),
        (2, (-0.26964, 0.0, -0.13152), 1.0, hinge(50.0, 90.0)),
        (3, (0.0491756, 0.0, -0.183526), 1.0, hinge(100.0, 60.0)),
        (0, (-0.133, 0.0, -0.23036), 1.0, hinge(30.0, 90.0)),
        (5, (0.118548, 0.0, -0.17576), 1.0, hinge(60.0, 60.0)),
        (6, (0.078288, 0.0, -0.116066), 1.0, hinge(30.0, 50.0)),
    ]
    return Morphology("cheetah", [Node(p, np.array(e, dtype=np.float64), _R, a, j) for p, e, a, j in spec])


def reacher_release(scenario: str = "reach") -> Morphology:
    """The authors' release's reacher (its ``morphology.predefined.reacher``, the paper's Human
    reach row): the arm base, two links of 0.7 m (radius 0.04) and a 1 mm end link (radius
    0.05), all hinged about z with limit 140 deg and gear 80. `scenario`: reach or push."""
    links = [(0, 0.7, 0.04), (1, 0.7, 0.04), (2, 0.001, 0.05)]
    base = Node(-1, np.array(ARM_BASE_EXTENT, dtype=np.float64), ARM_BASE_RADIUS, 0.0, None)
    return Morphology(
        scenario,
        [base] + [Node(p, np.array([x, 0.0, 0.0]), r, 1.0, Joint("hinge_z", 140.0, 80.0)) for p, x, r in links],
    )


PREDEFINED_BODIES: dict[str, Callable[[str], Morphology]] = {
    "cheetah": lambda scenario: cheetah(),
    "reacher": reacher,
    "cheetah_release": lambda scenario: cheetah_release(),
    "reacher_release": reacher_release,
}
"""The hand-designed bodies by name (a scenario's `evaluation.human` names one): name -> a
function of the scenario name the body is made for."""


def predefined(name: str, scenario: str) -> Morphology:
    if name not in PREDEFINED_BODIES:
        raise MorphologyError(f"body: {name!r} is not a predefined body; allowed: {', '.join(PREDEFINED_BODIES)}")
    return PREDEFINED_BODIES[name](scenario)


def fixed_structure_body(sc: Scenario) -> Morphology:
    """The body whose structure a fixed-structure scenario keeps: its Human body (the cheetah)."""
    if not sc.morphology.fixed_structure or sc.evaluation.human is None:
        raise ValueError(f"scenario {sc.name!r}: no fixed structure (morphology.fixed_structure and evaluation.human)")
    return predefined(sc.evaluation.human, sc.name)


# Limb pairs of a fixed structure that start at the same point by design (the cheetah's head and
# front thigh both hang on the torso's front end). Their centre lines touch for every parameter
# set, which is a degenerate capsule contact (SPEC 2 Decision), so the scene excludes these pairs
# from collision and the crossing check skips them. By predefined body.
STRUCTURAL_EXCLUDES: dict[str, tuple[tuple[int, int], ...]] = {"cheetah": ((1, 5),)}


def structural_excludes(scenario: str) -> tuple[tuple[int, int], ...]:
    """Node pairs that never collide in `scenario`: its fixed structure's (empty for evolved ones)."""
    sc = default_scenario(scenario)
    if not sc.morphology.fixed_structure or sc.evaluation.human is None:
        return ()
    return STRUCTURAL_EXCLUDES.get(sc.evaluation.human, ())
