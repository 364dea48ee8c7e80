"""Range checks of a body against its scenario, and `parse_body` (JSON -> checked body).

Every error is a `MorphologyError` whose one-line message starts with the node and field, e.g.
``node 3.radius: 0.09 is out of range [0.04, 0.07]``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..scenarios import JOINT_TYPES, Scenario, load_scenario, scenario_names
from .tree import ARM_BASE_EXTENT, ARM_BASE_RADIUS, Joint, Morphology, MorphologyError, Node, cut_repr, finite_number


def _range(where: str, v: float, lo: float, hi: float) -> None:
    if not lo <= v <= hi:
        raise MorphologyError(f"{where}: {v:g} is out of range [{lo:g}, {hi:g}]")


def check_ranges(body: Morphology, scenario: Scenario) -> None:
    """Raise `MorphologyError` naming the node and field of the first rule `body` breaks.

    Checks, in order: structure (the rules `Morphology.from_dict` enforces, on the objects); the
    scenario name; node count in [min_nodes, max_nodes]; per node: |extent[k]| <= extent_max[k]
    (exactly 0 where the max is 0), length > 0 (no minimum limb length: SPEC 2), radius in
    range, root attachment 0 (a root has no parent), fixed attachment where the scenario has
    one; an arm's root is its base (extent (0.001, 0, 0), radius 0.0699); the joint (the root:
    null; others: a type from hinge_axes, or fixed if allow_fixed; limit in range; gear an
    integer in range, also for fixed joints); children per node <= max_children; chains (node
    i's parent is i-1); fixed structure (parents and joint types of the predefined body).
    Touching or crossing centre lines are accepted (SPEC 2). The release's limb rule is a
    placement-time rule that mutation does not re-check on moved subtrees, so it is not
    required of a finished body here; `validity.first_violation` checks it (order-free) too.
    """
    _check_contract(body)
    m = scenario.morphology
    if body.scenario != scenario.name:
        raise MorphologyError(
            f"body.scenario: {cut_repr(body.scenario)} does not match scenario {cut_repr(scenario.name)}"
        )
    n = body.num_nodes
    if not m.min_nodes <= n <= m.max_nodes:
        raise MorphologyError(f"body.nodes: {n} nodes, out of range [{m.min_nodes}, {m.max_nodes}]")
    emax = m.extent_max
    for i, node in enumerate(body.nodes):
        w = f"node {i}"
        e = node.extent
        if i == 0 and m.root == "fixed_base":
            if tuple(float(v) for v in e) != ARM_BASE_EXTENT or node.radius != ARM_BASE_RADIUS:
                raise MorphologyError(
                    f"{w}: an arm's root is its base, extent {list(ARM_BASE_EXTENT)} and radius {ARM_BASE_RADIUS}, "
                    f"got extent {[float(v) for v in e]} and radius {node.radius:g}"
                )
        else:
            for k, axis in enumerate("xyz"):
                if emax[k] == 0.0:
                    if e[k] != 0.0:
                        raise MorphologyError(f"{w}.extent[{k}]: {e[k]:g} must be 0 (no limb extent along {axis} here)")
                else:
                    _range(f"{w}.extent[{k}]", float(e[k]), -emax[k], emax[k])
            if not (float(e[0]) ** 2 + float(e[1]) ** 2 + float(e[2]) ** 2) > 0.0:
                raise MorphologyError(f"{w}.extent: a limb needs a length > 0")
            _range(f"{w}.radius", node.radius, *m.radius)
        if i == 0:
            if node.attachment != 0.0:
                raise MorphologyError(f"{w}.attachment: the root has no parent, must be 0, got {node.attachment:g}")
        elif m.fixed_attachment is not None and node.attachment != m.fixed_attachment:
            raise MorphologyError(f"{w}.attachment: must be {m.fixed_attachment:g} here, got {node.attachment:g}")
        j = node.joint
        if i == 0 and j is not None:
            if m.root == "fixed_base" and j.type == "fixed":
                continue  # an arm's base written as welded: the same body as a null joint
            link = "the welded base" if m.root == "fixed_base" else f"the {m.root} root"
            raise MorphologyError(f"{w}.joint: must be null (the root's link to the world is {link})")
        if j is not None:
            allowed = tuple(m.hinge_axes) + (("fixed",) if m.allow_fixed and i > 0 else ())
            if j.type not in allowed:
                raise MorphologyError(
                    f"{w}.joint.type: {cut_repr(j.type)} is not allowed here; allowed: {', '.join(allowed)}"
                )
            _range(f"{w}.joint.limit", j.limit, *m.limit)
            _range(f"{w}.joint.gear", j.gear, *m.gear)
            if j.gear != int(j.gear):
                raise MorphologyError(
                    f"{w}.joint.gear: {j.gear:g} must be an integer in [{m.gear[0]:g}, {m.gear[1]:g}]"
                )
    if m.fixed_structure:
        _check_structure(body, scenario)
    else:
        counts = [0] * n
        for node in body.nodes[1:]:
            counts[node.parent] += 1
        for i, c in enumerate(counts):
            if c > m.max_children:
                raise MorphologyError(f"node {i}: {c} children, at most {m.max_children} allowed")
    if m.chain:
        for i, node in enumerate(body.nodes[1:], start=1):
            if node.parent != i - 1:
                raise MorphologyError(f"node {i}.parent: bodies here are chains, must be {i - 1}, got {node.parent}")


def _contract_fast_ok(body: Morphology) -> bool:
    """Quick pass of `_check_contract` for well-formed bodies (False: run the full check)."""
    if type(body) is not Morphology or body.scenario not in scenario_names() or not body.nodes:
        return False
    values: list[Any] = []
    for i, node in enumerate(body.nodes):
        if type(node) is not Node or type(node.parent) is not int:
            return False
        if not (node.parent == -1 if i == 0 else 0 <= node.parent < i):
            return False
        e = node.extent
        if type(e) is not np.ndarray or e.shape != (3,) or e.dtype != np.float64:
            return False
        j = node.joint
        if j is None:
            if i > 0:
                return False
            values += (node.radius, node.attachment)
        else:
            if type(j) is not Joint or j.type not in JOINT_TYPES:
                return False
            values += (node.radius, node.attachment, j.limit, j.gear)
        values += e.tolist()
    if any(type(v) is not float and type(v) is not int for v in values):
        return False
    try:
        if not all(math.isfinite(v) for v in values):
            return False
    except OverflowError:  # an int beyond float range: the full check names it
        return False
    return all(node.radius > 0 and 0.0 <= node.attachment <= 1.0 for node in body.nodes)


def _check_contract(body: Morphology) -> None:
    """The structural rules of `Morphology.from_dict`, for a body built in code."""
    if _contract_fast_ok(body):
        return
    if not isinstance(body, Morphology):
        raise MorphologyError(f"body: expected a Morphology, got {type(body).__name__}")
    if body.scenario not in scenario_names():
        raise MorphologyError(f"body.scenario: {cut_repr(body.scenario)} is not one of {', '.join(scenario_names())}")
    if not body.nodes:
        raise MorphologyError("body.nodes: expected a non-empty list")
    for i, node in enumerate(body.nodes):
        w = f"node {i}"
        if not isinstance(node, Node):
            raise MorphologyError(f"{w}: expected a Node, got {type(node).__name__}")
        p = node.parent
        if isinstance(p, bool) or not isinstance(p, (int, np.integer)):
            raise MorphologyError(f"{w}.parent: expected an integer, got {cut_repr(p)}")
        if i == 0 and p != -1:
            raise MorphologyError(f"{w}.parent: the root must have parent -1, got {p}")
        if i > 0 and not 0 <= p < i:
            raise MorphologyError(f"{w}.parent: must be in [0, {i - 1}] (a parent before its child), got {p}")
        e = np.asarray(node.extent)
        if e.shape != (3,) or e.dtype.kind not in "fiu":
            raise MorphologyError(f"{w}.extent: expected 3 numbers, got {cut_repr(node.extent)}")
        for k in range(3):
            finite_number(f"{w}.extent[{k}]", e[k])
        if finite_number(f"{w}.radius", node.radius) <= 0:
            raise MorphologyError(f"{w}.radius: must be > 0, got {node.radius}")
        if not 0.0 <= finite_number(f"{w}.attachment", node.attachment) <= 1.0:
            raise MorphologyError(f"{w}.attachment: must be in [0, 1], got {node.attachment}")
        j = node.joint
        if j is None:
            if i > 0:
                raise MorphologyError(f"{w}.joint: a non-root node needs a joint (use type fixed for a rigid link)")
            continue
        if not isinstance(j, Joint):
            raise MorphologyError(f"{w}.joint: expected a Joint or None, got {type(j).__name__}")
        if j.type not in JOINT_TYPES:
            raise MorphologyError(f"{w}.joint.type: {cut_repr(j.type)} is not one of {', '.join(JOINT_TYPES)}")
        finite_number(f"{w}.joint.limit", j.limit)
        finite_number(f"{w}.joint.gear", j.gear)


def _check_structure(body: Morphology, scenario: Scenario) -> None:
    from .predefined import fixed_structure_body

    ref = fixed_structure_body(scenario)
    if body.num_nodes != ref.num_nodes:
        raise MorphologyError(
            f"body.nodes: {body.num_nodes} nodes; the {scenario.name} structure is fixed at {ref.num_nodes}"
        )
    for i, (node, want) in enumerate(zip(body.nodes, ref.nodes)):
        if node.parent != want.parent:
            raise MorphologyError(
                f"node {i}.parent: the {scenario.name} structure is fixed, must be {want.parent}, got {node.parent}"
            )
        t = None if node.joint is None else node.joint.type
        t_want = None if want.joint is None else want.joint.type
        if t != t_want:
            raise MorphologyError(
                f"node {i}.joint.type: the {scenario.name} structure is fixed, must be {t_want}, got {t}"
            )


def parse_body(data: Any, scenario: Scenario | str | None = None) -> Morphology:
    """`Morphology.from_dict` + `check_ranges`; `scenario` defaults to the body's own (loaded)."""
    body = Morphology.from_dict(data)
    if scenario is None:
        scenario = body.scenario
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    check_ranges(body, scenario)
    return body
