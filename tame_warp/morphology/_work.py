"""Working form of a body for sampling and mutation: flat lists of floats, cheap to copy and edit.

Not public. `Work.from_body` / `Work.to_body` convert to and from `Morphology` (always copies).
"""

from __future__ import annotations

import numpy as np

from ..scenarios import MorphologyConfig, Scenario
from .tree import Joint, Morphology, MorphologyError, Node
from .validity import body_geoms, leaf_ok, limb_geom

Vec = tuple[float, float, float]


class Work:
    __slots__ = ("scenario", "parent", "ext", "rad", "att", "jtype", "limit", "gear", "origin")

    def __init__(self, scenario: str):
        self.scenario = scenario
        self.parent: list[int] = []
        self.ext: list[Vec] = []
        self.rad: list[float] = []
        self.att: list[float] = []
        self.jtype: list[str | None] = []  # None: no joint (a locomotion root)
        self.limit: list[float] = []
        self.gear: list[float] = []
        # per node: its index in the body `from_body` started from, -1 for a limb added since
        # (bookkeeping only: no random draws depend on it)
        self.origin: list[int] = []

    @property
    def n(self) -> int:
        return len(self.parent)

    def add(self, parent: int, ext: Vec, rad: float, att: float, jtype: str | None, limit: float, gear: float) -> int:
        self.parent.append(int(parent))
        self.ext.append((float(ext[0]), float(ext[1]), float(ext[2])))
        self.rad.append(float(rad))
        self.att.append(float(att))
        self.jtype.append(jtype)
        self.limit.append(float(limit))
        self.gear.append(float(gear))
        self.origin.append(-1)
        return len(self.parent) - 1

    def copy(self) -> "Work":
        w = Work(self.scenario)
        for name in Work.__slots__[1:]:
            setattr(w, name, list(getattr(self, name)))
        return w

    def num_joints(self) -> int:
        return sum(1 for t in self.jtype if t is not None and t != "fixed")

    def child_counts(self) -> list[int]:
        counts = [0] * len(self.parent)
        for p in self.parent[1:]:
            counts[p] += 1
        return counts

    def leaves(self) -> list[int]:
        counts = self.child_counts()
        return [i for i in range(1, len(counts)) if counts[i] == 0]

    def remove(self, drop: set[int]) -> None:
        """Delete the given nodes (leaves, never the root); re-index, keeping topological order."""
        keep = [i for i in range(self.n) if i not in drop]
        new_index = {old: new for new, old in enumerate(keep)}
        self.parent = [-1 if self.parent[i] < 0 else new_index[self.parent[i]] for i in keep]
        for name in ("ext", "rad", "att", "jtype", "limit", "gear", "origin"):
            old = getattr(self, name)
            setattr(self, name, [old[i] for i in keep])

    def geoms(self) -> list[tuple]:
        return body_geoms(self.parent, self.ext, self.att, self.rad)

    @classmethod
    def from_body(cls, body: Morphology) -> "Work":
        w = cls(body.scenario)
        for n in body.nodes:
            j = n.joint
            w.add(n.parent, tuple(n.extent), n.radius, n.attachment,
                  None if j is None else j.type, 0.0 if j is None else j.limit, 0.0 if j is None else j.gear)
        w.origin = list(range(w.n))
        return w

    def to_body(self) -> Morphology:
        nodes = []
        for i in range(self.n):
            t = self.jtype[i]
            joint = None if t is None else Joint(t, self.limit[i], self.gear[i])
            nodes.append(Node(self.parent[i], np.array(self.ext[i], dtype=np.float64), self.rad[i], self.att[i], joint))
        return Morphology(self.scenario, nodes)


# ---- random parameters (uniform in the scenario's ranges) ---------------------------------------


def extent_bounds(m: MorphologyConfig) -> tuple[list[float], list[float]]:
    """Per-axis (low, high) of a limb extent: [-max, max], and x in [min_length, max] if positive."""
    hi = [float(v) for v in m.extent_max]
    lo = [-v for v in hi]
    if m.extent_sign == "positive":
        lo[0] = min(m.min_length, hi[0])
    return lo, hi


def random_extent(m: MorphologyConfig, rng: np.random.Generator) -> Vec:
    """Uniform per axis in `extent_bounds` (exactly 0 on axes with max 0); redrawn while shorter
    than min_length."""
    lo, hi = extent_bounds(m)
    return _extent_from(lo, hi, m.min_length * m.min_length, rng, rng.random(3).tolist())


def _extent_from(lo, hi, min2: float, rng: np.random.Generator, u: list[float]) -> Vec:
    for _ in range(1_000_000):
        e0 = 0.0 if hi[0] == 0.0 else lo[0] + (hi[0] - lo[0]) * u[0]
        e1 = 0.0 if hi[1] == 0.0 else lo[1] + (hi[1] - lo[1]) * u[1]
        e2 = 0.0 if hi[2] == 0.0 else lo[2] + (hi[2] - lo[2]) * u[2]
        if e0 * e0 + e1 * e1 + e2 * e2 >= min2:
            return (e0, e1, e2)
        u = rng.random(3).tolist()
    raise MorphologyError(f"sampling: no limb of length >= min_length {min2 ** 0.5} can be drawn")


def random_joint(m: MorphologyConfig, rng: np.random.Generator) -> tuple[str, float, float]:
    u = rng.random(3).tolist()
    axes = m.hinge_axes
    jtype = axes[min(int(u[0] * len(axes)), len(axes) - 1)]
    lo, hi = m.limit
    glo, ghi = m.gear
    return jtype, lo + (hi - lo) * u[1], glo + (ghi - glo) * u[2]


def random_root(sc: Scenario, rng: np.random.Generator) -> Work:
    """A one-node body: the root uniform in ranges; an arm's root gets its hinge to the world."""
    m = sc.morphology
    w = Work(sc.name)
    ext = random_extent(m, rng)
    rad = float(rng.uniform(*m.radius))
    if m.root == "fixed_base":
        w.add(-1, ext, rad, 0.0, *random_joint(m, rng))
    else:
        w.add(-1, ext, rad, 0.0, None, 0.0, 0.0)
    return w


def grow_limb(m: MorphologyConfig, rng: np.random.Generator, geoms: list[tuple], parent: int, retries: int):
    """The first valid of up to `retries` random child limbs of `parent`, or None.

    A child limb: extent as `random_extent`, radius uniform, attachment uniform in [0, 1] (or the
    scenario's fixed one), joint as `random_joint` (drawn for the accepted limb only). Returns
    (limb_geom, extent, radius, attachment, joint type, limit, gear).
    """
    pg = geoms[parent]
    lo, hi = extent_bounds(m)
    min2 = m.min_length * m.min_length
    r_lo, r_hi = m.radius
    fixed = m.fixed_attachment
    u: list = []
    for k in range(retries):
        if k % _CHUNK == 0:
            u = rng.random((_CHUNK, 5)).tolist()  # one call per chunk of candidates
        c = u[k % _CHUNK]
        ext = _extent_from(lo, hi, min2, rng, c)
        rad = r_lo + (r_hi - r_lo) * c[3]
        att = c[4] if fixed is None else float(fixed)
        g = limb_geom(pg[0] + att * pg[3], pg[1] + att * pg[4], pg[2] + att * pg[5], ext[0], ext[1], ext[2], rad)
        if leaf_ok(geoms, parent, g):
            return (g, ext, rad, att, *random_joint(m, rng))
    return None


_CHUNK = 8
