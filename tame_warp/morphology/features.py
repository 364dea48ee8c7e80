"""Classifier inputs (SPEC section 4): the line graph of a body, and a flat vector for MLPs.

Line graph: one graph node per actuated joint, in `Morphology.joint_nodes()` order. Row j is

    [limb features of the joint's parent node | limb features of its child node | joint features]

limb features (``limb_dim``: 5 for arms, 11 for locomotion):
    0-2   extent / extent_max per axis (0 on an axis whose max is 0)
    3     (radius - lo) / (hi - lo)
    4     attachment
    5-7   (locomotion only) the limb's start point at rest, relative to the root's start (the
          root starts at the origin; SPEC sections 4 and 8: "segment features relative to the
          root's start"), m; independent of the start height and of where the body is placed
    8-10  (locomotion only) the limb's end point at rest, relative to the root's start
joint features (5):
    0     (limit - lo) / (hi - lo)
    1     (gear - lo) / (hi - lo)
    2-4   one-hot of the joint type over JOINT_TYPES = (fixed, hinge_y, hinge_z)

A root without a joint (locomotion roots; an arm's base capsule, SPEC section 2) has no row: the
rows are the actuated joints only, so a body of n nodes whose non-root nodes all hinge has n - 1
rows (an arm with its base: links 1..n-1, each hinged to the previous node). A joint whose
parent is the world (an arm root that carries a joint, as before the base) has zero parent limb
features. A range with hi == lo normalises to 0.

Edges (SPEC sections 4 and 8): joints j1 != j2 are connected, in both directions, when they share
a body: the child of one is the parent or child of the other, or both have the same parent.
Limbs joined by a *fixed* joint count as one body (a fixed child is welded to its parent), so two
hinges on either side of a fixed link share it. No self loops. Every directed edge is listed
**twice**, as the release's edge list does: under GraphConv's sum aggregation (the classifier's
default) each neighbour then counts twice, which is what produced the paper's Table 1; mean
aggregation is unchanged by the doubling. Edges are sorted by (source, target), so each pair's
two copies are adjacent: E = 4 x (number of joint pairs that share a body).

The classifier concatenates each row with its state (SPEC section 4): `joint_bodies(body)` gives,
per joint, (parent node index, or -1 for the world, child node index), so that the final xyz of
those two bodies can be gathered (locomotion: 6 values; push: the 6 box coordinates instead).
"""

from __future__ import annotations

import numpy as np

from ..scenarios import JOINT_TYPES, Scenario
from .tree import Morphology
from .validity import body_arrays

JOINT_FEATURES = 2 + len(JOINT_TYPES)
EDGE_MULTIPLICITY = 2  # copies of each directed line-graph edge (SPEC section 4: the release lists each twice)


def limb_dim(scenario: Scenario) -> int:
    return 5 + (6 if scenario.kind == "locomotion" else 0)


def feature_dim(scenario: Scenario) -> int:
    """Columns of `line_graph` node features (without the state the classifier appends)."""
    return 2 * limb_dim(scenario) + JOINT_FEATURES


def _norm(v: np.ndarray | np.floating, lo: float, hi: float) -> np.ndarray:
    if hi == lo:
        return np.zeros_like(v)
    return (v - lo) / (hi - lo)


def limb_features(body: Morphology, scenario: Scenario) -> np.ndarray:
    """(n, limb_dim) float64: the limb features of every node (columns in the module docstring)."""
    m = scenario.morphology
    starts, ext, rad, _ = body_arrays(body)
    emax = np.array(m.extent_max, dtype=np.float64)
    scaled = np.divide(ext, emax, out=np.zeros_like(ext), where=emax > 0)
    att = np.array([n.attachment for n in body.nodes], dtype=np.float64)
    cols = [scaled, _norm(rad, *m.radius)[:, None], att[:, None]]
    if scenario.kind == "locomotion":
        cols += [starts, starts + ext]
    return np.concatenate(cols, axis=1)


def joint_features(body: Morphology, scenario: Scenario, nodes: list[int] | None = None) -> np.ndarray:
    """(len(nodes), 5) float64 joint features of the given nodes (default: `joint_nodes()`)."""
    m = scenario.morphology
    nodes = body.joint_nodes() if nodes is None else nodes
    out = np.zeros((len(nodes), JOINT_FEATURES))
    for row, i in enumerate(nodes):
        j = body.nodes[i].joint
        if j is None:
            continue
        out[row, 0] = _norm(np.float64(j.limit), *m.limit)
        out[row, 1] = _norm(np.float64(j.gear), *m.gear)
        out[row, 2 + JOINT_TYPES.index(j.type)] = 1.0
    return out


def joint_bodies(body: Morphology) -> np.ndarray:
    """(J, 2) int64: per actuated joint (joint_nodes order), (parent node or -1 for the world, child node).

    A root without a joint (locomotion, an arm's base) has no row; its children's rows name it
    as their parent (node 0), so their parent state is the root's (the base's) xpos.
    """
    js = body.joint_nodes()
    return np.array([[body.nodes[i].parent, i] for i in js], dtype=np.int64).reshape(-1, 2)


def _rigid_groups(body: Morphology) -> list[int]:
    """Body id of each node: its own index, or its parent's group if it hangs on a fixed joint."""
    g = list(range(body.num_nodes))
    for i, n in enumerate(body.nodes):
        if n.parent >= 0 and (n.joint is None or not n.joint.actuated):
            g[i] = g[n.parent]
    return g


def line_graph(body: Morphology, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(node_feats (J, feature_dim) float32, edge_index (2, E) int64) of the body's line graph.

    edge_index lists every directed edge `EDGE_MULTIPLICITY` (2) times (module docstring).
    """
    limbs = limb_features(body, scenario)
    jb = joint_bodies(body)
    ld = limbs.shape[1]
    parent_feats = np.zeros((len(jb), ld))
    has_parent = jb[:, 0] >= 0
    parent_feats[has_parent] = limbs[jb[has_parent, 0]]
    feats = np.concatenate([parent_feats, limbs[jb[:, 1]], joint_features(body, scenario)], axis=1)
    g = _rigid_groups(body)
    bodies = [{g[c]} | ({g[p]} if p >= 0 else set()) for p, c in jb]
    # every directed edge twice (SPEC section 4: the release's doubled edge list)
    edges = [
        (a, b)
        for a in range(len(jb))
        for b in range(len(jb))
        if a != b and bodies[a] & bodies[b]
        for _ in range(EDGE_MULTIPLICITY)
    ]
    edge_index = np.array(edges, dtype=np.int64).reshape(-1, 2).T.copy()
    return feats.astype(np.float32), edge_index


def adjacency(edge_index: np.ndarray, size: int) -> np.ndarray:
    """(size, size) float32 edge counts of a line graph's `edge_index`: ``adj[i, j]`` = edges
    j -> i (row i sums over its sources, PyG's flow), 2 for a neighbour since every edge is listed
    twice; rows past the graph's joints stay zero (padding)."""
    adj = np.zeros((size, size), dtype=np.float32)
    if edge_index.size:
        np.add.at(adj, (edge_index[1], edge_index[0]), 1.0)
    return adj


def flat_dim(scenario: Scenario) -> int:
    """Length of `flat_features`: max_nodes slots of (present flag, limb features, joint features)."""
    return scenario.morphology.max_nodes * (1 + limb_dim(scenario) + JOINT_FEATURES)


def flat_features(body: Morphology, scenario: Scenario) -> np.ndarray:
    """(flat_dim,) float32 for an MLP classifier (the cheetah variant).

    Slot i (of max_nodes) is node i: [1, limb features, joint features (zeros for no joint)];
    slots past the body's size are all zeros.
    """
    m = scenario.morphology
    if body.num_nodes > m.max_nodes:
        raise ValueError(f"body has {body.num_nodes} nodes, more than max_nodes {m.max_nodes}")
    width = 1 + limb_dim(scenario) + JOINT_FEATURES
    out = np.zeros((m.max_nodes, width))
    n = body.num_nodes
    out[:n, 0] = 1.0
    out[:n, 1 : 1 + limb_dim(scenario)] = limb_features(body, scenario)
    out[:n, 1 + limb_dim(scenario) :] = joint_features(body, scenario, list(range(n)))
    return out.reshape(-1).astype(np.float32)
