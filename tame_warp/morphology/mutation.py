"""Mutation of a body (SPEC section 2 "Mutation", with both of its Decisions).

One pass, on a copy of the body:

1. every node (the 2d/3d root too; never an arm's base) is picked with ``node_prob`` (0.35);
2. a picked node resamples its geometry with ``geometry_prob`` (0.4): extent + N(0, extent_std)
   per axis clipped to +-extent_max (axes with max 0 stay 0), radius + N(0, (hi - lo) *
   radius_std_frac) clipped, attachment + N(0, attachment_std) clipped to [0, 1] (unchanged
   where the scenario fixes it; a root has none). Up to ``node_retries`` (100) draws until
   `validity.redrawn_limb_ok` (the release's rule for this limb against every limb but its own
   children; none for a root or a fixed structure), else the node keeps its old geometry;
3. independently, with ``joint_prob`` (0.2; 3d 0.24) it perturbs its joint: limit +
   N(0, limit_std) clipped to range, gear + N(0, gear_std) clipped and rounded to an integer,
   and with ``axis_change_prob`` the hinge switches to another of ``hinge_axes``.
   **Decision:** joints do mutate (the release restored the old values);
4. every leaf (of the body after step 3) is removed with ``leaf_remove_prob`` while the size
   is above min_nodes (3);
5. trees: every node (of the body after step 4, in index order) with fewer than
   ``grow_max_children`` (2) children grows a random valid limb with ``grow_prob`` (0.1) while
   the size is below max_nodes, drawn as at sampling, up to ``grow_retries`` (250) draws.
   **Decision:** it is attached to the node being visited (the release attached it to a leaf
   left over from step 4). Chains (arms): one link grows at the tip with probability
   1 - 0.8^n (n = nodes after step 4) while the size is below max_nodes: what the release's
   rule amounts to for chains. New limbs are appended, so existing nodes keep their indices
   (removals re-index, keeping topological order);
6. the pass is repeated only if no node was picked, removed or added: a picked node that
   happened not to change still counts, so some children are exact copies of their parent,
   as in the release.

Fixed-structure scenarios (the cheetah) skip steps 4-5: only parameters evolve.
"""

from __future__ import annotations

import numpy as np

from ..scenarios import Scenario
from ._work import Work, grow_limb
from .predefined import structural_excludes
from .tree import Morphology, MorphologyError
from .validity import body_geoms, redrawn_limb_ok

MAX_PASSES = 10_000  # a pass that changes nothing is repeated; this many means the rates are all 0
CHAIN_GROW_BASE = 0.8  # arms: the tip grows with probability 1 - 0.8^n


def mutate(body: Morphology, scenario: Scenario, rng: np.random.Generator) -> Morphology:
    """A mutated copy of `body` (never modifies the input); may equal it (step 6)."""
    return mutate_tracked(body, scenario, rng)[0]


def mutate_tracked(body: Morphology, scenario: Scenario, rng: np.random.Generator) -> tuple[Morphology, list[int]]:
    """`mutate` (the same random draws, the same child) plus, per node of the child, the index
    of the node of `body` it descends from, or -1 for a limb grown by this mutation. Used to
    carry per-joint policy parameters from parent to child (NGE, tame_warp.evolve.nge)."""
    w = Work.from_body(body)
    for _ in range(MAX_PASSES):
        if mutation_pass(w, scenario, rng):
            return w.to_body(), list(w.origin)
    raise MorphologyError(
        f"mutation: nothing picked, removed or added in {MAX_PASSES} passes; check the {scenario.name} mutation probabilities"
    )


def mutation_pass(w: Work, sc: Scenario, rng: np.random.Generator) -> bool:
    """One pass of steps 1-5 on `w` in place; returns whether a node was picked, removed or added."""
    touched = _perturb_nodes(w, sc, rng)
    if not sc.morphology.fixed_structure:
        touched |= _remove_leaves(w, sc, rng)
        touched |= _grow(w, sc, rng)
    return touched


def _perturb_nodes(w: Work, sc: Scenario, rng: np.random.Generator) -> bool:
    m, mu = sc.morphology, sc.mutation
    emax = [float(v) for v in m.extent_max]
    r_lo, r_hi = m.radius
    r_std = (r_hi - r_lo) * mu.radius_std_frac
    l_lo, l_hi = m.limit
    g_lo, g_hi = m.gear
    free_att = m.fixed_attachment is None
    skip_root = m.root == "fixed_base"  # an arm's base is never mutated
    exempt = structural_excludes(sc.name)
    picked = False
    draws = rng.random((len(w.parent), 3)).tolist()  # per node: pick, geometry, joint
    for i, (u_pick, u_geo, u_joint) in enumerate(draws):
        if (i == 0 and skip_root) or u_pick >= mu.node_prob:
            continue
        picked = True
        if u_geo < mu.geometry_prob:
            for _ in range(mu.node_retries):
                noise = rng.normal(0.0, mu.extent_std, 3).tolist()
                old = w.ext[i]
                e = [0.0 if emax[k] == 0.0 else min(max(old[k] + noise[k], -emax[k]), emax[k]) for k in range(3)]
                rad = min(max(w.rad[i] + rng.normal(0.0, r_std), r_lo), r_hi)
                att = w.att[i]
                if i > 0 and free_att:
                    att = min(max(att + rng.normal(0.0, mu.attachment_std), 0.0), 1.0)
                exts, rads, atts = list(w.ext), list(w.rad), list(w.att)
                exts[i], rads[i], atts[i] = (e[0], e[1], e[2]), rad, att
                if redrawn_limb_ok(body_geoms(w.parent, exts, atts, rads), w.parent, i, exempt):
                    w.ext[i], w.rad[i], w.att[i] = exts[i], rad, att
                    break
        if u_joint < mu.joint_prob and w.jtype[i] is not None and w.jtype[i] != "fixed":
            w.limit[i] = min(max(w.limit[i] + rng.normal(0.0, mu.limit_std), l_lo), l_hi)
            w.gear[i] = float(round(min(max(w.gear[i] + rng.normal(0.0, mu.gear_std), g_lo), g_hi)))
            others = [a for a in m.hinge_axes if a != w.jtype[i]]
            if others and rng.random() < mu.axis_change_prob:
                w.jtype[i] = others[int(rng.integers(len(others)))]
    return picked


def _remove_leaves(w: Work, sc: Scenario, rng: np.random.Generator) -> bool:
    m, p = sc.morphology, sc.mutation.leaf_remove_prob
    size = w.n
    drop: set[int] = set()
    leaves = w.leaves()
    for leaf, u in zip(leaves, rng.random(len(leaves)).tolist()):
        if size <= m.min_nodes:
            break
        if u < p:
            drop.add(leaf)
            size -= 1
    if drop:
        w.remove(drop)
    return bool(drop)


def _grow(w: Work, sc: Scenario, rng: np.random.Generator) -> bool:
    m, mu = sc.morphology, sc.mutation
    if m.chain:
        if w.n >= m.max_nodes or rng.random() >= 1.0 - CHAIN_GROW_BASE**w.n:
            return False
        limb = grow_limb(m, rng, w.geoms(), w.n - 1, mu.grow_retries)
        if limb is None:
            return False
        _, ext, rad, att, jtype, limit, gear = limb
        w.add(w.n - 1, ext, rad, att, jtype, limit, gear)
        return True
    counts = w.child_counts()
    grown = False
    geoms = None
    for i, u in enumerate(rng.random(len(counts)).tolist()):
        if w.n >= m.max_nodes:
            break
        if counts[i] >= mu.grow_max_children or u >= mu.grow_prob:
            continue
        if geoms is None:
            geoms = w.geoms()
        limb = grow_limb(m, rng, geoms, i, mu.grow_retries)
        if limb is not None:
            g, ext, rad, att, jtype, limit, gear = limb
            w.add(i, ext, rad, att, jtype, limit, gear)
            geoms.append(g)
            grown = True
    return grown
