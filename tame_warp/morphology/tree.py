"""The body tree: capsule limbs joined by hinges, and its JSON contract (docs/morphology.md).

Pure numpy. A body is a list of nodes in topological order (a parent before its children).
Geometry is in the body frame at rest: the root starts at the origin, a child starts at
``parent.start + attachment * parent.extent`` and ends at ``start + extent``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenarios import JOINT_TYPES, scenario_names

# An arm's root node is its base (SPEC 2 "Arm base"): a capsule welded to the world at
# (0, 0, 0.1), never mutated; link 1 hinges about z at its end.
ARM_BASE_EXTENT = (0.001, 0.0, 0.0)
ARM_BASE_RADIUS = 0.0699


class MorphologyError(ValueError):
    """A malformed or out-of-range body; the message names the node and the field."""


@dataclass
class Joint:
    type: str  # fixed | hinge_y | hinge_z (axes of the parent's limb basis, see `limb_basis`)
    limit: float  # symmetric range, degrees
    gear: float

    @property
    def actuated(self) -> bool:
        return self.type != "fixed"


@dataclass
class Node:
    parent: int
    extent: np.ndarray  # (3,) world-frame vector from the limb's start to its end at rest
    radius: float
    attachment: float  # in [0, 1]: where along the parent's extent this limb starts
    joint: Joint | None  # joint to the parent (or to the world for an arm's root)

    def copy(self) -> Node:
        j = None if self.joint is None else Joint(self.joint.type, self.joint.limit, self.joint.gear)
        return Node(self.parent, np.array(self.extent, dtype=np.float64), float(self.radius), float(self.attachment), j)


@dataclass
class Morphology:
    scenario: str
    nodes: list[Node] = field(default_factory=list)

    # ---- structure -------------------------------------------------------------------------
    @property
    def num_nodes(self) -> int:
        return len(self.nodes)

    @property
    def num_joints(self) -> int:
        """Actuated joints: the ones that execute primitives and carry classifier labels."""
        return sum(1 for n in self.nodes if n.joint is not None and n.joint.actuated)

    def joint_nodes(self) -> list[int]:
        """Indices of the nodes whose joint (to their parent) is actuated, in node order."""
        return [i for i, n in enumerate(self.nodes) if n.joint is not None and n.joint.actuated]

    def children(self, i: int) -> list[int]:
        return [j for j, n in enumerate(self.nodes) if n.parent == i]

    def leaves(self) -> list[int]:
        parents = {n.parent for n in self.nodes}
        return [i for i in range(len(self.nodes)) if i not in parents and i != 0]

    def depth(self) -> int:
        d = [0] * len(self.nodes)
        for i, n in enumerate(self.nodes):
            d[i] = 1 if n.parent < 0 else d[n.parent] + 1
        return max(d) if d else 0

    def copy(self) -> Morphology:
        return Morphology(self.scenario, [n.copy() for n in self.nodes])

    # ---- geometry --------------------------------------------------------------------------
    def starts(self) -> np.ndarray:
        """(n, 3) limb start points in the body frame."""
        out = np.zeros((len(self.nodes), 3))
        for i, n in enumerate(self.nodes):
            if n.parent >= 0:
                p = self.nodes[n.parent]
                out[i] = out[n.parent] + n.attachment * p.extent
        return out

    def ends(self) -> np.ndarray:
        return self.starts() + np.array([n.extent for n in self.nodes]).reshape(-1, 3)

    def joint_axis(self, i: int, frame: str) -> np.ndarray:
        """World-frame unit axis of node i's hinge (zeros for a fixed joint or no joint), by the
        scenario's `morphology.hinge_frame` rule `frame` (SPEC 2).

        world (2d, the cheetah, arms): `hinge_y` turns about world y, `hinge_z` about world z.
        parent_limb (3d): rows y / z of the parent limb's frame (`limb_basis`), except for the
        root's children, which use the identity basis: world y / world z (the release does this,
        whether or not the axis is perpendicular to the root limb).
        """
        if frame not in ("world", "parent_limb"):
            raise MorphologyError(f"morphology.hinge_frame: {frame!r} is not one of world, parent_limb")
        n = self.nodes[i]
        if n.joint is None or not n.joint.actuated:
            return np.zeros(3)
        if n.parent <= 0 or frame == "world":
            return np.array([0.0, 1.0, 0.0]) if n.joint.type == "hinge_y" else np.array([0.0, 0.0, 1.0])
        _, y, z = limb_basis(self.nodes[n.parent].extent)
        return y if n.joint.type == "hinge_y" else z

    # ---- JSON contract ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "nodes": [
                {
                    "parent": int(n.parent),
                    "extent": [float(v) for v in n.extent],
                    "radius": float(n.radius),
                    "attachment": float(n.attachment),
                    "joint": None
                    if n.joint is None
                    else {"type": n.joint.type, "limit": float(n.joint.limit), "gear": float(n.joint.gear)},
                }
                for n in self.nodes
            ],
        }

    @classmethod
    def from_dict(cls, data: Any) -> Morphology:
        """Parse the JSON contract; structural and type errors name the node and field.

        Range checks against a scenario are in `tame_warp.morphology.check_ranges`.
        """
        if not isinstance(data, dict):
            raise MorphologyError(f"body: expected an object, got {type(data).__name__}")
        extra = sorted(map(_key, set(data) - {"scenario", "nodes"}))
        if extra:
            raise MorphologyError(f"body.{extra[0]}: unknown field; allowed: scenario, nodes")
        scenario = data.get("scenario")
        if scenario not in scenario_names():
            raise MorphologyError(f"body.scenario: {cut_repr(scenario)} is not one of {', '.join(scenario_names())}")
        raw_nodes = data.get("nodes")
        if not isinstance(raw_nodes, list) or not raw_nodes:
            raise MorphologyError("body.nodes: expected a non-empty list")
        if len(raw_nodes) > 64:
            raise MorphologyError(f"body.nodes: {len(raw_nodes)} nodes, at most 64 allowed")
        nodes = [_parse_node(i, raw, len(raw_nodes)) for i, raw in enumerate(raw_nodes)]
        if nodes[0].parent != -1:
            raise MorphologyError(f"node 0.parent: the root must have parent -1, got {nodes[0].parent}")
        return cls(scenario, nodes)


_NODE_FIELDS = ("parent", "extent", "radius", "attachment", "joint")


def cut_repr(v: Any, width: int = 40) -> str:
    """repr for an error line, cut to `width` characters (a JSON int may have 4000 digits)."""
    r = repr(v)
    return r if len(r) <= width else r[: width - 3] + "..."


def _key(k: Any) -> str:
    """An unknown field's name for an error line: plain if printable, else its (cut) repr."""
    return k if isinstance(k, str) and k.isprintable() and 0 < len(k) <= 40 else cut_repr(k)


def finite_number(where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise MorphologyError(f"{where}: expected a number, got {cut_repr(v)}")
    try:
        f = float(v)  # an int beyond float range raises OverflowError
    except OverflowError:
        f = math.inf
    if not math.isfinite(f):
        raise MorphologyError(f"{where}: must be finite, got {cut_repr(v)}")
    return f


def _parse_node(i: int, raw: Any, count: int) -> Node:
    where = f"node {i}"
    if not isinstance(raw, dict):
        raise MorphologyError(f"{where}: expected an object, got {type(raw).__name__}")
    extra = sorted(map(_key, set(raw) - set(_NODE_FIELDS)))
    if extra:
        raise MorphologyError(f"{where}.{extra[0]}: unknown field; allowed: {', '.join(_NODE_FIELDS)}")
    missing = [f for f in _NODE_FIELDS if f not in raw]
    if missing:
        raise MorphologyError(f"{where}.{missing[0]}: missing field")
    parent = raw["parent"]
    if isinstance(parent, bool) or not isinstance(parent, int):
        raise MorphologyError(f"{where}.parent: expected an integer, got {cut_repr(parent)}")
    if i == 0 and parent != -1:
        raise MorphologyError(f"{where}.parent: the root must have parent -1, got {cut_repr(parent)}")
    if i > 0 and not 0 <= parent < i:
        raise MorphologyError(
            f"{where}.parent: must be in [0, {i - 1}] (a parent before its child), got {cut_repr(parent)}"
        )
    ext = raw["extent"]
    if not isinstance(ext, (list, tuple)) or len(ext) != 3:
        raise MorphologyError(f"{where}.extent: expected 3 numbers, got {cut_repr(ext)}")
    extent = np.array([finite_number(f"{where}.extent[{k}]", v) for k, v in enumerate(ext)])
    radius = finite_number(f"{where}.radius", raw["radius"])
    if radius <= 0:
        raise MorphologyError(f"{where}.radius: must be > 0, got {radius}")
    attachment = finite_number(f"{where}.attachment", raw["attachment"])
    if not 0.0 <= attachment <= 1.0:
        raise MorphologyError(f"{where}.attachment: must be in [0, 1], got {attachment}")
    j = raw["joint"]
    joint = None
    if j is not None:
        if not isinstance(j, dict):
            raise MorphologyError(f"{where}.joint: expected an object or null, got {type(j).__name__}")
        jextra = sorted(map(_key, set(j) - {"type", "limit", "gear"}))
        if jextra:
            raise MorphologyError(f"{where}.joint.{jextra[0]}: unknown field; allowed: type, limit, gear")
        for f in ("type", "limit", "gear"):
            if f not in j:
                raise MorphologyError(f"{where}.joint.{f}: missing field")
        if j["type"] not in JOINT_TYPES:
            raise MorphologyError(f"{where}.joint.type: {cut_repr(j['type'])} is not one of {', '.join(JOINT_TYPES)}")
        joint = Joint(
            j["type"],
            finite_number(f"{where}.joint.limit", j["limit"]),
            finite_number(f"{where}.joint.gear", j["gear"]),
        )
    elif i > 0:
        raise MorphologyError(f"{where}.joint: a non-root node needs a joint (use type fixed for a rigid link)")
    return Node(parent, extent, radius, attachment, joint)


def limb_basis(extent: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The release's frame of a 3d limb with extent e (SPEC 2): rows (x, y, z) of what scipy's
    `Rotation.align_vectors` gives it. x = e / |e|; z = (0, -s e_z, s e_y) / sqrt(e_y^2 + e_z^2)
    with s = +1 if e_y >= 0 else -1 (perpendicular to the limb and to world x, z_z >= 0);
    y = z x x. A limb along world +-x has z = (0, 0, 1). A zero extent is taken along +x.
    """
    e = np.asarray(extent, dtype=np.float64)
    length = float(np.linalg.norm(e))
    x = e / length if length > 0.0 else np.array([1.0, 0.0, 0.0])
    ey, ez = float(e[1]), float(e[2])
    if length == 0.0 or (ey == 0.0 and ez == 0.0):
        z = np.array([0.0, 0.0, 1.0])
    else:
        s = 1.0 if ey >= 0.0 else -1.0
        z = np.array([0.0, -s * ez, s * ey]) / math.hypot(ey, ez)
    y = np.cross(z, x) + 0.0  # + 0.0: no negative zeros in a written axis
    return x, y, z + 0.0
