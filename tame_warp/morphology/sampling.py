"""Random bodies (SPEC section 2 "Sampling").

Trees (2d, 3d): the root is uniform in the ranges (extent per axis U(-max, max), radius
uniform). Nodes are expanded from a LIFO stack (depth-first; the paper says BFS, the release
does this): a popped node gets ``child_tries`` (3) trials, each growing a child with
probability ``child_prob`` while the body has fewer than ``max_nodes`` (10) nodes; a grown child
is pushed, so the last child grown is expanded next. A child has extent as the root, radius and
attachment uniform, a hinge axis uniform from ``hinge_axes``, limit uniform and gear
int(U(lo, hi + 1)); its geometry is redrawn up to ``sample_retries`` (200) times until the
limb is valid (`validity.new_limb_ok`: the release's rule against every limb placed so far),
else that trial grows nothing. The whole body is redrawn until it has
at least ``min_joints`` (3) joints, so 4-10 nodes.

Arms (``chain``): start from the welded base (`ARM_BASE_*`) and add links at the tip until the
node count, base included, reaches ``rng.integers(min_nodes, max_nodes + 1)`` (randint(3, 6)
inclusive, so 2-5 actuated links). A link: x = abs(U(-max, max)) (straight along +x), radius
uniform, attachment 1, hinge about z, limit uniform, integer gear; up to ``sample_retries``
draws for a valid one.

Fixed structure (cheetah): `predefined.cheetah` with new parameters: every limb keeps the
cheetah's direction with its length scaled by U(0.75, 1.25) (per axis clipped to +-extent_max),
radius, limit and gear uniform in range; joint types and attachments are the cheetah's. Only
parameters change, so the release's placement-time limb rule is not applied (nothing is placed)
and every draw is kept (touching centre lines are accepted: SPEC 2).
"""

from __future__ import annotations

import numpy as np

from ..scenarios import Scenario
from ._work import Work, grow_limb, random_gear, random_root
from .tree import Morphology, MorphologyError

MAX_BODY_DRAWS = 100_000  # whole-body redraws before giving up (a misconfigured scenario)
CHEETAH_SCALE = (0.75, 1.25)


def sample(scenario: Scenario, rng: np.random.Generator) -> Morphology:
    """A random valid body of `scenario` (within every range; see the module docstring)."""
    m = scenario.morphology
    if m.fixed_structure:
        return _sample_fixed(scenario, rng)
    if m.chain:
        return sample_chain(scenario, rng).to_body()
    for _ in range(MAX_BODY_DRAWS):
        w = _sample_tree(scenario, rng)
        if w.n >= m.min_nodes and w.num_joints() >= m.min_joints:
            return w.to_body()
    raise MorphologyError(f"sampling: no body of {m.min_joints}+ joints in {MAX_BODY_DRAWS} draws ({scenario.name})")


def _sample_tree(sc: Scenario, rng: np.random.Generator) -> Work:
    m = sc.morphology
    w = random_root(sc, rng)
    geoms = w.geoms()
    stack = [0]
    while stack and w.n < m.max_nodes:
        i = stack.pop()
        grown = 0
        for _ in range(m.child_tries):
            if w.n >= m.max_nodes or grown >= m.max_children:
                break
            if rng.random() >= m.child_prob:
                continue
            limb = grow_limb(m, rng, geoms, i, m.sample_retries)
            if limb is not None:
                g, e, r, a, jtype, limit, gear = limb
                stack.append(w.add(i, e, r, a, jtype, limit, gear))
                geoms.append(g)
                grown += 1
    return w


def sample_chain(sc: Scenario, rng: np.random.Generator) -> Work:
    """An arm: the base plus links at the tip up to randint(min_nodes, max_nodes) nodes."""
    m = sc.morphology
    w = random_root(sc, rng)
    target = int(rng.integers(m.min_nodes, m.max_nodes + 1))
    geoms = w.geoms()
    for _ in range(MAX_BODY_DRAWS):
        if w.n >= target:
            return w
        limb = grow_limb(m, rng, geoms, w.n - 1, m.sample_retries)
        if limb is not None:
            g, e, r, a, jtype, limit, gear = limb
            w.add(w.n - 1, e, r, a, jtype, limit, gear)
            geoms.append(g)
    raise MorphologyError(f"sampling: no valid {target}-node chain in {MAX_BODY_DRAWS} draws ({sc.name})")


def _sample_fixed(sc: Scenario, rng: np.random.Generator) -> Morphology:
    from .predefined import fixed_structure_body

    m = sc.morphology
    base = Work.from_body(fixed_structure_body(sc))
    emax = [float(v) for v in m.extent_max]
    n = base.n
    w = base.copy()
    w.scenario = sc.name
    u = rng.random((n, 4)).tolist()
    for i in range(n):
        scale = CHEETAH_SCALE[0] + (CHEETAH_SCALE[1] - CHEETAH_SCALE[0]) * u[i][0]
        e = [min(max(v * scale, -emax[k]), emax[k]) for k, v in enumerate(base.ext[i])]
        w.ext[i] = (e[0], e[1], e[2])
        w.rad[i] = m.radius[0] + (m.radius[1] - m.radius[0]) * u[i][1]
        w.limit[i] = m.limit[0] + (m.limit[1] - m.limit[0]) * u[i][2]
        w.gear[i] = random_gear(m, u[i][3])
    return w.to_body()
