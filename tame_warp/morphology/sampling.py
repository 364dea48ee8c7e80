"""Random bodies (SPEC section 2 "Sampling").

Trees (2d, 3d): the root is uniform in the ranges (extent per axis uniform in [-max, max], a limb
shorter than min_length redrawn; radius uniform). Nodes are expanded depth-first: a node gets
``child_tries`` tries, each growing a child with probability ``child_prob`` while it has fewer
than ``max_children`` children and the body fewer than ``max_nodes`` nodes; a new child is
expanded completely before its parent's next try. A child has attachment uniform in [0, 1] (or
the scenario's fixed attachment), a hinge axis uniform from ``hinge_axes``, limit and gear
uniform in range. An invalid new limb is redrawn up to ``sample_retries`` times, else that try
grows nothing. The whole body is redrawn until min_nodes <= size and num_joints >= min_joints.

Arms (``sample_by_mutation``): a one-node root (its hinge to the world base drawn like any joint)
is mutated (`mutation.mutation_pass`, repeated until something changes, i.e. `mutate`) until its
size equals ``rng.integers(min_nodes, max_nodes + 1)`` (the release: randint(3, max_nodes)).

Fixed structure (cheetah): `predefined.cheetah` with new parameters: every limb keeps the
cheetah's direction with its length scaled by U(0.75, 1.25) (per axis clipped to +-extent_max,
redrawn while shorter than min_length), radius, limit and gear uniform in range; joint types and
attachments are the cheetah's. An invalid body is redrawn whole (rejection sampling: uniform over
the valid parameter sets).
"""

from __future__ import annotations

import numpy as np

from ..scenarios import Scenario
from ._work import Work, grow_limb, random_root
from .mutation import MAX_PASSES, mutation_pass
from .tree import Morphology, MorphologyError
from .validity import limbs_valid

MAX_BODY_DRAWS = 100_000  # whole-body redraws before giving up (a misconfigured scenario)
CHEETAH_SCALE = (0.75, 1.25)


def sample(scenario: Scenario, rng: np.random.Generator) -> Morphology:
    """A random valid body of `scenario` (within every range; see the module docstring)."""
    m = scenario.morphology
    if m.fixed_structure:
        return _sample_fixed(scenario, rng)
    if m.sample_by_mutation:
        return _sample_by_mutation(scenario, rng).to_body()
    for _ in range(MAX_BODY_DRAWS):
        w = _sample_tree(scenario, rng)
        if w.n >= m.min_nodes and w.num_joints() >= m.min_joints:
            return w.to_body()
    raise MorphologyError(f"sampling: no body of {m.min_nodes}+ nodes in {MAX_BODY_DRAWS} draws ({scenario.name})")


def _sample_tree(sc: Scenario, rng: np.random.Generator) -> Work:
    m = sc.morphology
    w = random_root(sc, rng)
    geoms = w.geoms()
    counts = [0] * m.max_nodes

    def expand(i: int) -> None:
        for _ in range(m.child_tries):
            if counts[i] >= m.max_children or len(geoms) >= m.max_nodes:
                return
            if rng.random() >= m.child_prob:
                continue
            limb = grow_limb(m, rng, geoms, i, m.sample_retries)
            if limb is not None:
                g, e, r, a, jtype, limit, gear = limb
                j = w.add(i, e, r, a, jtype, limit, gear)
                geoms.append(g)
                counts[i] += 1
                expand(j)

    expand(0)
    return w


def _sample_by_mutation(sc: Scenario, rng: np.random.Generator) -> Work:
    m = sc.morphology
    w = random_root(sc, rng)
    target = int(rng.integers(m.min_nodes, m.max_nodes + 1))
    while w.n != target:
        for _ in range(MAX_PASSES):
            if mutation_pass(w, sc, rng):
                break
        else:
            raise MorphologyError(f"sampling: mutation changes nothing ({sc.name}); check the probabilities")
    return w


def _sample_fixed(sc: Scenario, rng: np.random.Generator) -> Morphology:
    from .predefined import fixed_structure_body

    m = sc.morphology
    base = Work.from_body(fixed_structure_body(sc.name))
    emax = [float(v) for v in m.extent_max]
    min2 = m.min_length * m.min_length
    n = base.n
    for _ in range(MAX_BODY_DRAWS):
        w = base.copy()
        w.scenario = sc.name
        u = rng.random((n, 4)).tolist()
        for i in range(n):
            while True:
                scale = CHEETAH_SCALE[0] + (CHEETAH_SCALE[1] - CHEETAH_SCALE[0]) * u[i][0]
                e = [min(max(v * scale, -emax[k]), emax[k]) for k, v in enumerate(base.ext[i])]
                if e[0] * e[0] + e[1] * e[1] + e[2] * e[2] >= min2:
                    break
                u[i][0] = float(rng.random())
            w.ext[i] = (e[0], e[1], e[2])
            w.rad[i] = m.radius[0] + (m.radius[1] - m.radius[0]) * u[i][1]
            w.limit[i] = m.limit[0] + (m.limit[1] - m.limit[0]) * u[i][2]
            w.gear[i] = m.gear[0] + (m.gear[1] - m.gear[0]) * u[i][3]
        if limbs_valid(w.geoms(), w.parent):
            return w.to_body()
    raise MorphologyError(f"sampling: no valid {sc.name} body in {MAX_BODY_DRAWS} draws")
