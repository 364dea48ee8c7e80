"""Mutation of a body (SPEC section 2 "Mutation", with both of its Decisions).

One pass, on a copy of the body:

1. every node (except an arm's root) is picked with ``node_prob``;
2. a picked node resamples its geometry with ``geometry_prob``: extent + N(0, extent_std) per
   axis clipped to +-extent_max (axes with max 0 stay 0; ``extent_sign: positive`` keeps
   x >= min_length), radius + N(0, (hi - lo) * radius_std_frac) clipped, attachment +
   N(0, attachment_std) clipped to [0, 1] (unchanged when the scenario fixes it; a root has none);
3. independently, with ``joint_prob`` it perturbs its (actuated) joint: limit + N(0, limit_std),
   gear + N(0, gear_std), both clipped to range, and with ``axis_change_prob`` the hinge switches
   to another of ``hinge_axes``. **Decision:** joints do mutate (the release reset them).
   The node's children start at ``attachment`` along it, so they move with it; if the new
   geometry makes the body invalid (or a limb shorter than min_length), the noise is redrawn,
   up to ``node_retries`` times, else the node keeps its old values;
4. every leaf (of the body as it is after step 3) is removed with ``leaf_remove_prob`` while the
   size is above min_nodes; a removal that would leave fewer than min_joints joints is skipped;
5. every node (of the body after step 4, in index order) with a free child slot grows a new
   random limb with ``grow_prob`` while the size is below max_nodes; the limb is drawn like at
   sampling and redrawn up to ``grow_retries`` times until valid. **Decision:** it is attached
   to the node being visited (the release attached it elsewhere). New limbs are appended, so
   existing nodes keep their indices (removals re-index, keeping topological order);
6. if nothing changed, the pass is repeated.

Fixed-structure scenarios (the cheetah) skip steps 4-5: only parameters evolve.
"""

from __future__ import annotations

import numpy as np

from ..scenarios import Scenario
from ._work import Work, grow_limb
from .tree import Morphology, MorphologyError
from .validity import body_geoms, limbs_valid

MAX_PASSES = 10_000  # a pass that changes nothing is repeated; this many means the rates are all 0


def mutate(body: Morphology, scenario: Scenario, rng: np.random.Generator) -> Morphology:
    """A mutated copy of `body` (never modifies the input); always differs from it."""
    return mutate_tracked(body, scenario, rng)[0]


def mutate_tracked(body: Morphology, scenario: Scenario, rng: np.random.Generator) -> tuple[Morphology, list[int]]:
    """`mutate` (the same random draws, the same child) plus, per node of the child, the index
    of the node of `body` it descends from, or -1 for a limb grown by this mutation. Used to
    carry per-joint policy parameters from parent to child (NGE, tame_warp.nge)."""
    w = Work.from_body(body)
    for _ in range(MAX_PASSES):
        if mutation_pass(w, scenario, rng):
            return w.to_body(), list(w.origin)
    raise MorphologyError(
        f"mutation: nothing changed in {MAX_PASSES} passes; check the {scenario.name} mutation probabilities"
    )


def mutation_pass(w: Work, sc: Scenario, rng: np.random.Generator) -> bool:
    """One pass of steps 1-5 on `w` in place; returns whether anything changed."""
    changed = _perturb_nodes(w, sc, rng)
    if not sc.morphology.fixed_structure:
        changed |= _remove_leaves(w, sc, rng)
        changed |= _grow(w, sc, rng)
    return changed


def _perturb_nodes(w: Work, sc: Scenario, rng: np.random.Generator) -> bool:
    m, mu = sc.morphology, sc.mutation
    emax = [float(v) for v in m.extent_max]
    x_lo = min(m.min_length, emax[0]) if m.extent_sign == "positive" else -emax[0]
    lows = (x_lo, -emax[1], -emax[2])
    min2 = m.min_length * m.min_length
    r_lo, r_hi = m.radius
    r_std = (r_hi - r_lo) * mu.radius_std_frac
    l_lo, l_hi = m.limit
    g_lo, g_hi = m.gear
    free_att = m.fixed_attachment is None
    skip_root = sc.kind == "arm"
    changed = False
    draws = rng.random((len(w.parent), 3)).tolist()  # per node: pick, geometry, joint
    for i, (u_pick, u_geo, u_joint) in enumerate(draws):
        if i == 0 and skip_root:
            continue
        if u_pick >= mu.node_prob:
            continue
        do_geo = u_geo < mu.geometry_prob
        actuated = w.jtype[i] is not None and w.jtype[i] != "fixed"
        do_joint = u_joint < mu.joint_prob and actuated
        if not (do_geo or do_joint):
            continue
        for _ in range(mu.node_retries):
            if do_geo:
                noise = rng.normal(0.0, mu.extent_std, 3).tolist()
                old = w.ext[i]
                e = [
                    0.0 if emax[k] == 0.0 else min(max(old[k] + noise[k], lows[k]), emax[k])
                    for k in range(3)
                ]
                ext = (e[0], e[1], e[2])
                rad = min(max(w.rad[i] + rng.normal(0.0, r_std), r_lo), r_hi)
                att = w.att[i]
                if i > 0 and free_att:
                    att = min(max(att + rng.normal(0.0, mu.attachment_std), 0.0), 1.0)
            if do_joint:
                limit = min(max(w.limit[i] + rng.normal(0.0, mu.limit_std), l_lo), l_hi)
                gear = min(max(w.gear[i] + rng.normal(0.0, mu.gear_std), g_lo), g_hi)
                jtype = w.jtype[i]
                others = [a for a in m.hinge_axes if a != jtype]
                if others and rng.random() < mu.axis_change_prob:
                    jtype = others[int(rng.integers(len(others)))]
            if do_geo:
                if e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < min2:
                    continue
                exts = list(w.ext)
                rads = list(w.rad)
                atts = list(w.att)
                exts[i], rads[i], atts[i] = ext, rad, att
                if not limbs_valid(body_geoms(w.parent, exts, atts, rads), w.parent):
                    continue
                if ext != w.ext[i] or rad != w.rad[i] or att != w.att[i]:
                    changed = True
                w.ext[i], w.rad[i], w.att[i] = ext, rad, att
            if do_joint:
                if limit != w.limit[i] or gear != w.gear[i] or jtype != w.jtype[i]:
                    changed = True
                w.limit[i], w.gear[i], w.jtype[i] = limit, gear, jtype
            break
    return changed


def _remove_leaves(w: Work, sc: Scenario, rng: np.random.Generator) -> bool:
    m, p = sc.morphology, sc.mutation.leaf_remove_prob
    size = w.n
    joints = w.num_joints()
    drop: set[int] = set()
    leaves = w.leaves()
    for leaf, u in zip(leaves, rng.random(len(leaves)).tolist()):
        if size <= m.min_nodes:
            break
        if u < p:
            actuated = w.jtype[leaf] is not None and w.jtype[leaf] != "fixed"
            if actuated and joints - 1 < m.min_joints:
                continue
            drop.add(leaf)
            size -= 1
            joints -= actuated
    if drop:
        w.remove(drop)
    return bool(drop)


def _grow(w: Work, sc: Scenario, rng: np.random.Generator) -> bool:
    m, mu = sc.morphology, sc.mutation
    counts = w.child_counts()
    grown = False
    geoms = None
    for i, u in enumerate(rng.random(len(counts)).tolist()):
        if w.n >= m.max_nodes:
            break
        if counts[i] >= m.max_children or u >= mu.grow_prob:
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
