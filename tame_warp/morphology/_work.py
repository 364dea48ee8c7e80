"""Working form of a body for sampling and mutation: flat lists of floats, cheap to copy and edit.

Not public. `Work.from_body` / `Work.to_body` convert to and from `Morphology` (always copies).
"""

from __future__ import annotations

import numpy as np

from ..scenarios import MorphologyConfig, Scenario
from .tree import ARM_BASE_EXTENT, ARM_BASE_RADIUS, Joint, Morphology, Node
from .validity import body_geoms, limb_geom, new_limb_ok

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

    def copy(self) -> Work:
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
    def from_body(cls, body: Morphology) -> Work:
        w = cls(body.scenario)
        for n in body.nodes:
            j = n.joint
            w.add(
                n.parent,
                tuple(n.extent),
                n.radius,
                n.attachment,
                None if j is None else j.type,
                0.0 if j is None else j.limit,
                0.0 if j is None else j.gear,
            )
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


def random_extent(m: MorphologyConfig, rng: np.random.Generator) -> Vec:
    """U(-max, max) per axis (exactly 0 on axes with max 0); x = abs(U(-max, max)) for
    extent_sign positive (arms: links start straight along +x). No minimum length (SPEC 2)."""
    return extent_from(m, rng.random(3).tolist())


def extent_from(m: MorphologyConfig, u: list[float]) -> Vec:
    hi = m.extent_max
    e = [0.0 if hi[k] == 0.0 else -hi[k] + 2.0 * hi[k] * u[k] for k in range(3)]
    if m.extent_sign == "positive":
        e[0] = abs(e[0])
    return (e[0], e[1], e[2])


def random_gear(m: MorphologyConfig, u: float) -> float:
    """int(U(lo, hi + 1)): gears are integers in [lo, hi] (SPEC 2: int(U(50, 90)) in 2d)."""
    lo, hi = m.gear
    return float(min(int(lo + (hi + 1.0 - lo) * u), int(hi)))


def random_joint(m: MorphologyConfig, rng: np.random.Generator) -> tuple[str, float, float]:
    u = rng.random(3).tolist()
    axes = m.hinge_axes
    jtype = axes[min(int(u[0] * len(axes)), len(axes) - 1)]
    lo, hi = m.limit
    return jtype, lo + (hi - lo) * u[1], random_gear(m, u[2])


def random_root(sc: Scenario, rng: np.random.Generator) -> Work:
    """A one-node body: an arm's welded base (SPEC 2 "Arm base"), else a root uniform in ranges."""
    m = sc.morphology
    w = Work(sc.name)
    if m.root == "fixed_base":
        w.add(-1, ARM_BASE_EXTENT, ARM_BASE_RADIUS, 0.0, None, 0.0, 0.0)
        return w
    ext = random_extent(m, rng)
    rad = float(rng.uniform(*m.radius))
    w.add(-1, ext, rad, 0.0, None, 0.0, 0.0)
    return w


def grow_limb(m: MorphologyConfig, rng: np.random.Generator, geoms: list[tuple], parent: int, retries: int):
    """The first valid of up to `retries` random child limbs of `parent`, or None.

    A child limb: extent as `random_extent`, radius uniform, attachment uniform in [0, 1] (or the
    scenario's fixed one), checked by `validity.new_limb_ok`; its joint (`random_joint`) is drawn
    for the accepted limb only. Returns (limb_geom, extent, radius, attachment, joint type,
    limit, gear).
    """
    pg = geoms[parent]
    r_lo, r_hi = m.radius
    fixed = m.fixed_attachment
    u: list = []
    for k in range(retries):
        if k % _CHUNK == 0:
            u = rng.random((_CHUNK, 5)).tolist()  # one call per chunk of candidates
        c = u[k % _CHUNK]
        ext = extent_from(m, c)
        rad = r_lo + (r_hi - r_lo) * c[3]
        att = c[4] if fixed is None else float(fixed)
        g = limb_geom(pg[0] + att * pg[3], pg[1] + att * pg[4], pg[2] + att * pg[5], ext[0], ext[1], ext[2], rad)
        if new_limb_ok(geoms, parent, g):
            return (g, ext, rad, att, *random_joint(m, rng))
    return None


_CHUNK = 8
