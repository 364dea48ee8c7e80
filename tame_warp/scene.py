"""Bodies -> `mujoco.MjSpec` -> one `MjModel` for a whole population.

Every body of a population lives in one world, each in its own *slot* placed side by side
along y. Collisions: a slot's geoms (limbs, its own terrain, its boxes) share one
contype/conaffinity bit, so limbs collide with each other (MuJoCo drops parent-child pairs)
and with their own terrain, never with another slot. Hence at most 30 slots per model.

Padding: every slot has exactly `max_nodes` limb bodies and the same number of hinge joints
and actuators, whatever its body. Unused limbs are *parked*: children of the slot root with a
hinge whose axis passes through their (negligible, 1e-9 kg) mass, no contacts, gear 0. Each
slot stays one kinematic tree of constant size, so two populations of a run compile to models
of identical sizes and Warp never recompiles between generations.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .mjwarp_upload import NXN_PAIR_LIMIT
from .morphology import Morphology
from .morphology.predefined import structural_excludes
from .scenarios import Scenario, max_joints

MAX_SLOTS = 30
ALL_BITS = (1 << 31) - 1
PARKED_MASS = 1e-9
BOX_HALF = 0.1  # push: 0.2 m boxes, 8 kg each (MuJoCo's default density 1000)
BOX_XY = ((0.9, 0.65), (0.9, -0.65))
BOX_FRICTION = (1.0, 0.005, 0.0001)  # MuJoCo's default: the release sets none on the boxes (SPEC 3)
BOX_Z_RANGE = 0.02  # the boxes' slide z is limited to +-0.02 m (SPEC 3 "Push scenario")
ARM_BASE_Z = 0.1
START_Z = 0.1  # the lowest centre-line point of a body at rest starts this high (SPEC 2)


@dataclass
class PopulationModel:
    """One compiled model holding a population, with the index maps the rollout code needs."""

    model: mujoco.MjModel
    spec: mujoco.MjSpec
    scenario: Scenario
    bodies: list[Morphology | None]  # per slot; None = empty (fully parked) slot
    limb_body: np.ndarray  # (slots, max_nodes) MuJoCo body id of node k of slot s
    node_active: np.ndarray  # (slots, max_nodes) bool
    joint_actuator: np.ndarray  # (slots, max_joints) actuator id of actuated joint j of slot s
    joint_active: np.ndarray  # (slots, max_joints) bool
    actuator_active: np.ndarray  # (nu,) float 0/1
    box_body: np.ndarray  # (slots, 2) box body ids (push) or empty (slots, 0)
    qpos_slot: np.ndarray  # (nq,) slot of each qpos coordinate
    dof_slot: np.ndarray  # (nv,) slot of each dof
    noise_qpos_adr: np.ndarray  # qpos addresses of active hinge joints (task environments' reset noise)
    noise_dof_adr: np.ndarray  # dof addresses of the same hinges (reset noise on qvel)
    slot_origin: np.ndarray  # (slots, 3) world position of each slot's body frame origin
    terrains: list[np.ndarray | None] = field(default_factory=list)

    @property
    def slots(self) -> int:
        return len(self.bodies)

    def body(self, slot: int) -> Morphology:
        """The body in `slot`; an empty slot is an error here (callers ask about real bodies)."""
        b = self.bodies[slot]
        if b is None:
            raise ValueError(f"slot: {slot} is empty (this model's bodies are in slots 0..{self.slots - 1})")
        return b

    def sizes(self) -> dict[str, int]:
        """The sizes that decide Warp's compiled kernels; equal across a run's generations."""
        m = self.model
        return {k: int(getattr(m, k)) for k in SIZE_KEYS}


SIZE_KEYS = (
    "nbody",
    "ngeom",
    "njnt",
    "nq",
    "nv",
    "nu",
    "nhfield",
    "nhfielddata",
    "npair",
    "nexclude",
    "nmocap",
    "nsensor",
)


def terrain_columns(sc: Scenario) -> int:
    """Box columns per slot of the scenario's terrain (2d 60, 3d 900; none as a height field)."""
    t = sc.terrain
    if t.kind == "none" or t.form != "boxes":
        return 0
    ncol, nrow = t.resolution
    return ncol if t.kind == "gauss1d" else ncol * nrow


def pairs_per_slot(sc: Scenario) -> int:
    """The most geom pairs of one slot that can collide: its limbs with each other, limbs and
    boxes with the plane and the slot's terrain, boxes with limbs and each other."""
    limbs, boxes = sc.morphology.max_nodes, (2 if sc.rollout.state == "boxes" else 0)
    ground = 1 + (terrain_columns(sc) if sc.terrain.kind != "none" and sc.terrain.form == "boxes" else 1)
    return limbs * (limbs - 1) // 2 + (limbs + boxes) * ground + boxes * limbs + boxes * (boxes - 1) // 2


def slots_per_model(sc: Scenario, wanted: int) -> int:
    """Bodies per padded mjwarp model: `wanted`, at most MAX_SLOTS, and few enough that the pairs
    that can collide stay under mujoco_warp's NXN broadphase limit (3d: 27; docs/rollouts.md).
    Above it upstream picks a SAP broadphase that needs every geom pair listed."""
    return max(1, min(wanted, MAX_SLOTS, (NXN_PAIR_LIMIT - 1) // pairs_per_slot(sc)))


def slot_spacing(sc: Scenario) -> float:
    if sc.kind == "arm":
        return 2.0 * sc.morphology.max_nodes * max(sc.morphology.extent_max) + 1.0
    if sc.terrain.kind != "none":
        return 2.0 * sc.terrain.half_size[1] + (0.5 if sc.terrain.kind == "gauss1d" else 1.0)
    return 1.5 if sc.morphology.root == "planar" else 12.0


def start_height(body: Morphology, sc: Scenario, on_terrain: bool = False) -> float:
    """Height of the root's start (SPEC 2 "Start height"): 0.1 - min_z, min_z (<= 0) the lowest
    limb centre-line end point at rest relative to the root's start (radii ignored), plus
    ``physics.start_clearance`` (2d 0.16, 3d 0.18) exactly when the body stands on a terrain.
    An arm's base is welded at ARM_BASE_Z."""
    if sc.morphology.root == "fixed_base":
        return ARM_BASE_Z
    min_z = min(0.0, float(np.min(body.starts()[:, 2])), float(np.min(body.ends()[:, 2])))
    return START_Z - min_z + (sc.physics.start_clearance if on_terrain else 0.0)


# ---- terrain ------------------------------------------------------------------------------
def terrain_points(sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The release's sample points: x = linspace(-hx, hx, ncol), y = linspace(-hy, hy, nrow)."""
    t = sc.terrain
    ncol, nrow = t.resolution
    return np.linspace(-t.half_size[0], t.half_size[0], ncol), np.linspace(-t.half_size[1], t.half_size[1], nrow)


def sample_terrain(sc: Scenario, rng: np.random.Generator) -> np.ndarray | None:
    """Terrain heights at the release's points (SPEC 3 "Terrain"), (nrow=y, ncol=x).

    2d: h_i = max_height * S(x_i) / max_i S(x_i), S a sum of `count` normalised normal pdfs with
    means U(mean_range) and standard deviations U(std_range), equal along y. 3d: S sums
    normalised bivariate pdfs, means U(mean_range)^2, covariance [[v1, c], [c, v2]] with v1, v2
    ~ U(std_range) and c = (U(0, 1) - 0.5) * U(std_range), all three redrawn together until
    |c| <= min(v1, v2).
    A narrow bump is taller than a wide one. Heights are absolute (the lowest is above 0).
    """
    t = sc.terrain
    if t.kind == "none":
        return None
    xs, ys = terrain_points(sc)
    if t.kind == "gauss1d":
        s = np.zeros_like(xs)
        for _ in range(t.count):
            mu, sd = rng.uniform(*t.mean_range), rng.uniform(*t.std_range)
            s += np.exp(-0.5 * ((xs - mu) / sd) ** 2) / (sd * math.sqrt(2.0 * math.pi))
        s = np.tile(s[None, :], (len(ys), 1))
    else:
        gx, gy = np.meshgrid(xs, ys)
        d_all = np.stack([gx, gy], -1)
        s = np.zeros_like(gx)
        for _ in range(t.count):
            centre = rng.uniform(*t.mean_range, size=2)
            while True:  # the release redraws all three until the covariance is diagonally dominant
                v1, v2 = rng.uniform(*t.std_range, size=2)
                c = (rng.uniform(0.0, 1.0) - 0.5) * rng.uniform(*t.std_range)
                if abs(c) <= min(v1, v2):
                    break
            cov = np.array([[v1, c], [c, v2]])
            det = float(np.linalg.det(cov))
            d = d_all - centre
            q = np.einsum("...i,ij,...j->...", d, np.linalg.inv(cov), d)
            s += np.exp(-0.5 * q) / (2.0 * math.pi * math.sqrt(det))
    return t.max_height * s / s.max()


def hfield_layout(h: np.ndarray) -> tuple[float, float]:
    """(geom z, elevation) that make a MuJoCo height field show the absolute heights `h`.

    MuJoCo rescales height-field data to [0, 1] (min to max), so the field stands at z = min(h)
    and spans max(h) - min(h): the surface is then h at every sample point."""
    lo, hi = float(h.min()), float(h.max())
    return lo, max(hi - lo, 1e-6)


# ---- building ----------------------------------------------------------------------------
def _bit(slot: int) -> int:
    return 1 << slot


def _add_limb_geom(body_spec, node, sc: Scenario, bit: int, density: float | None, name: str):
    g = body_spec.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.0, *[float(v) for v in node.extent]],
        size=[float(node.radius), 0.0, 0.0],
        contype=bit,
        conaffinity=bit,
        condim=sc.physics.condim,
        friction=[sc.physics.friction, 0.005, 0.0001],
    )
    if density is not None:
        g.density = density
    return g


def _hinge(body_spec, name, axis, limit_deg, sc: Scenario, root: bool = False):
    p = sc.physics
    lim = math.radians(limit_deg)
    return body_spec.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[float(v) for v in axis],
        range=[-lim, lim],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=p.damping,
        armature=p.armature,
        stiffness=0.0 if root else p.stiffness,
    )


def _cheetah_density(body: Morphology, total_mass: float) -> float:
    vol = 0.0
    for n in body.nodes:
        length = float(np.linalg.norm(n.extent))
        vol += math.pi * n.radius**2 * length + 4.0 / 3.0 * math.pi * n.radius**3
    return total_mass / vol


@dataclass
class _SlotNames:
    """Names of one slot's spec elements, in the order the index maps list them."""

    limbs: list[str]  # body of node k (then parked bodies)
    joints: list[str] = field(default_factory=list)  # actuated joints in node order, then parked hinges
    active: list[bool] = field(default_factory=list)  # per joint: a real joint (not parked)
    boxes: list[str] = field(default_factory=list)


def _add_slot(
    spec, sc: Scenario, slot: int, body: Morphology | None, origin: np.ndarray, pad: bool, on_terrain: bool
) -> _SlotNames:
    """Add one slot's body (or a fully parked placeholder): root, limbs, parked padding,
    actuators, push boxes, excluded pairs, in this order (the order fixes the model's ids)."""
    p = f"s{slot}_"
    root = _add_root(spec, sc, p, body, origin, on_terrain)
    names = _add_limbs(root, sc, p, body, _bit(slot))
    nmax = sc.morphology.max_nodes if pad else (body.num_nodes if body is not None else 1)
    jmax = max_joints(sc) if pad else (body.num_joints if body is not None else 0)
    _add_parked(root, sc, p, names, nmax, jmax, carrier=pad and sc.morphology.allow_fixed)
    if len(names.joints) != jmax:
        raise ValueError(f"slot {slot}: {len(names.joints)} joints, expected {jmax}")
    _add_actuators(spec, p, body, names)
    if sc.rollout.state == "boxes":
        names.boxes = _add_boxes(spec, sc, p, origin, _bit(slot))
    _add_excludes(spec, sc, p)
    return names


def _add_root(spec, sc: Scenario, p: str, body: Morphology | None, origin: np.ndarray, on_terrain: bool):
    """The slot's root body at its start height, with the scenario's root joints."""
    mcfg = sc.morphology
    root_pos = origin.copy()
    if body is not None:
        root_pos[2] = start_height(body, sc, on_terrain)
    elif mcfg.root == "fixed_base":
        root_pos[2] = ARM_BASE_Z
    # an arm's base has no joint: a child of the world body, welded to it
    root = spec.worldbody.add_body(name=f"{p}n0", pos=[float(v) for v in root_pos])
    if mcfg.root == "planar":
        for name, typ, axis in (
            ("rootx", "slide", (1, 0, 0)),
            ("rootz", "slide", (0, 0, 1)),
            ("rooty", "hinge", (0, 1, 0)),
        ):
            root.add_joint(
                name=p + name,
                type=mujoco.mjtJoint.mjJNT_SLIDE if typ == "slide" else mujoco.mjtJoint.mjJNT_HINGE,
                axis=list(axis),
                limited=mujoco.mjtLimited.mjLIMITED_FALSE,
            )
    elif mcfg.root == "free":
        root.add_freejoint(name=p + "root")
    return root


def _add_limbs(root, sc: Scenario, p: str, body: Morphology | None, bit: int) -> _SlotNames:
    """The body's limbs under `root` (node order) and its actuated hinges; an empty slot's root
    gets a parked ball instead."""
    names = _SlotNames(limbs=[f"{p}n0"])
    if body is None or not body.nodes:
        # an empty slot: the root is parked too (massless ball, no contacts)
        root.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], contype=0, conaffinity=0, mass=PARKED_MASS)
        return names
    density = _cheetah_density(body, sc.physics.total_mass) if sc.physics.total_mass else None
    nodes = body.nodes
    _add_limb_geom(root, nodes[0], sc, bit, density, f"{p}g0")
    specs = [root]
    for i in range(1, len(nodes)):
        n = nodes[i]
        par = body.nodes[n.parent]
        b = specs[n.parent].add_body(name=f"{p}n{i}", pos=[float(v) for v in n.attachment * par.extent])
        joint = n.joint
        assert joint is not None  # every node but the root has one (tree.py)
        if joint.actuated:
            _hinge(b, f"{p}j{i}", body.joint_axis(i, sc.morphology.hinge_frame), joint.limit, sc)
            names.joints.append(f"{p}j{i}")
            names.active.append(True)
        _add_limb_geom(b, n, sc, bit, density, f"{p}g{i}")
        specs.append(b)
        names.limbs.append(f"{p}n{i}")
    return names


def _add_parked(root, sc: Scenario, p: str, names: _SlotNames, nmax: int, jmax: int, carrier: bool) -> None:
    """Parked limbs and hinges up to nmax bodies and jmax joints, so every slot has the same
    bodies, joints and actuators. carrier: fixed joints leave hinges unused, so one extra parked
    body per slot carries them, and a slot's body and joint counts do not depend on how many of
    its joints are fixed."""
    parked_axis = [0, 1, 0] if sc.morphology.root == "planar" else [0, 0, 1]
    k = len(names.limbs)

    def parked_body(name):
        b = root.add_body(name=name, pos=[0.0, 0.0, 0.0])
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], contype=0, conaffinity=0, mass=PARKED_MASS)
        return b

    def parked_hinge(b, k):
        b.add_joint(name=f"{p}j{k}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=parked_axis, armature=1.0)
        names.joints.append(f"{p}j{k}")
        names.active.append(False)

    while len(names.limbs) < nmax:
        b = parked_body(f"{p}n{k}")
        if len(names.joints) < jmax:
            parked_hinge(b, k)
        names.limbs.append(f"{p}n{k}")
        k += 1
    if carrier:
        b = parked_body(f"{p}carrier")
        while len(names.joints) < jmax:
            parked_hinge(b, k)
            k += 1


def _add_actuators(spec, p: str, body: Morphology | None, names: _SlotNames) -> None:
    """One motor per joint (real: the node's gear; parked: gear 0), named after its node."""
    for j, jn in enumerate(names.joints):
        node_idx = int(jn.rsplit("j", 1)[1])
        joint = body.nodes[node_idx].joint if body is not None and names.active[j] else None
        gear = joint.gear if joint is not None else 0.0
        spec.add_actuator(
            name=f"{p}a{node_idx}",
            target=jn,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gear=[float(gear), 0, 0, 0, 0, 0],
            ctrlrange=[-1.0, 1.0],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )


def _add_boxes(spec, sc: Scenario, p: str, origin: np.ndarray, bit: int) -> list[str]:
    """SPEC 3 "Push scenario": two boxes, body frame on the floor, geom centre 0.1 up, slides x, y, z,
    MuJoCo's default friction (so an arm-box contact slides at 1.0, the larger of the two)."""
    box_names = []
    for bi, (bx, by) in enumerate(BOX_XY):
        bb = spec.worldbody.add_body(name=f"{p}box{bi}", pos=[origin[0] + bx, origin[1] + by, 0.0])
        for axis_name, axis in (("x", (1, 0, 0)), ("y", (0, 1, 0)), ("z", (0, 0, 1))):
            limited = axis_name == "z"
            bb.add_joint(
                name=f"{p}box{bi}_{axis_name}",
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=list(axis),
                limited=mujoco.mjtLimited.mjLIMITED_TRUE if limited else mujoco.mjtLimited.mjLIMITED_FALSE,
                range=[-BOX_Z_RANGE, BOX_Z_RANGE] if limited else [0.0, 0.0],
            )
        bb.add_geom(
            name=f"{p}boxg{bi}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[BOX_HALF] * 3,
            pos=[0.0, 0.0, BOX_HALF],
            contype=bit,
            conaffinity=bit,
            condim=sc.physics.condim,
            friction=list(BOX_FRICTION),
        )
        box_names.append(f"{p}box{bi}")
    return box_names


def _add_excludes(spec, sc: Scenario, p: str) -> None:
    """Limb pairs that never collide: an arm's base and link 1 (Decision, SPEC 2 "Arm base"),
    and a fixed structure's limbs that share a start point by design."""
    pairs = list(structural_excludes(sc.name))
    if sc.morphology.root == "fixed_base":
        pairs.append((0, 1))
    for a, b in pairs:
        spec.add_exclude(bodyname1=f"{p}n{a}", bodyname2=f"{p}n{b}")


def build_population(
    bodies: list[Morphology | None],
    sc: Scenario,
    *,
    slots: int | None = None,
    terrains: list[np.ndarray | None] | None = None,
    flat: bool = False,
    pad: bool = True,
    collision: str = "bits",
    reuse_terrain: bool = True,
) -> PopulationModel:
    """Build one model holding `bodies` side by side.

    slots: number of slots (>= len(bodies)); missing ones are empty placeholders, so a run
    keeps one model size even for a last, smaller batch. terrains: per-slot height maps from
    `sample_terrain` (None entries or flat=True give a shared ground plane). pad=False builds
    an unpadded model (for exporting a single body as MJCF). collision: "bits" (one
    contype/conaffinity bit per slot, the default) or "pairs" (every geom's bits cleared and
    one explicit <pair> per allowed geom pair, padded to a constant count; see docs/rollouts.md
    for which is faster). The terrain's form is the scenario's ``terrain.form``: "boxes" (the
    release's static box columns, one per sample point, standing on z = 0: SPEC 3) or "hfield"
    (one height field per slot with the same heights; not the paper's experiment).
    reuse_terrain: start the spec from `column_spec` (the same model, built in a fraction of the
    time); False adds every column anew.
    """
    _check_options(collision, sc.terrain.form)
    slots = len(bodies) if slots is None else slots
    if not 1 <= slots <= MAX_SLOTS:
        raise ValueError(f"slots: {slots} is out of range [1, {MAX_SLOTS}] (one collision bit per body)")
    if len(bodies) > slots:
        raise ValueError(f"bodies: {len(bodies)} bodies do not fit in {slots} slots")
    bodies = list(bodies) + [None] * (slots - len(bodies))
    use_terrain = not flat and sc.terrain.kind != "none"
    terrains, on_terrain = _slot_terrains(sc, terrains, slots, use_terrain)

    origins = np.array([[0.0, s * slot_spacing(sc), 0.0] for s in range(slots)])
    if use_terrain and sc.terrain.form == "boxes" and reuse_terrain:
        spec = column_spec(sc, terrains)
    else:
        spec = _new_spec(sc)
        _add_ground(spec, sc, terrains if use_terrain else None, origins)
    records = [_add_slot(spec, sc, s, bodies[s], origins[s], pad, on_terrain[s]) for s in range(slots)]
    if collision == "pairs":
        _explicit_pairs(spec, sc, bodies, use_terrain, pad)
    model = spec.compile()

    limb_body, node_active, joint_actuator, joint_active, box_body = _index_maps(model, sc, bodies, records)
    actuator_active = np.zeros(model.nu, dtype=np.float32)
    actuator_active[joint_actuator[joint_active]] = 1.0
    qpos_slot, dof_slot, noise_q, noise_d = _coordinate_slots(model, limb_body, node_active, box_body)
    return PopulationModel(
        model=model,
        spec=spec,
        scenario=sc,
        bodies=bodies,
        limb_body=limb_body,
        node_active=node_active,
        joint_actuator=joint_actuator,
        joint_active=joint_active,
        actuator_active=actuator_active,
        box_body=box_body,
        qpos_slot=qpos_slot,
        dof_slot=dof_slot,
        noise_qpos_adr=noise_q,
        noise_dof_adr=noise_d,
        slot_origin=origins,
        terrains=terrains,
    )


def _check_options(collision: str, form: str) -> None:
    if collision not in ("bits", "pairs"):
        raise ValueError(f"collision: {collision!r} is not one of bits, pairs")
    if form == "boxes" and collision == "pairs":
        raise ValueError("collision: pairs needs terrain.form=hfield (box columns collide by bits)")


def _slot_terrains(sc: Scenario, terrains, slots: int, use_terrain: bool) -> tuple[list, list[bool]]:
    """Per slot: its height map (a flat one where none is given, so nhfield/nhfielddata stay
    constant) and whether the body stands on a terrain; all None / False without terrain."""
    if not use_terrain:
        return [None] * slots, [False] * slots
    terrains = list(terrains) if terrains is not None else [None] * slots
    if len(terrains) < slots:
        terrains += [None] * (slots - len(terrains))
    on_terrain = [t is not None for t in terrains[:slots]]
    ncol, nrow = sc.terrain.resolution
    return [t if t is not None else np.zeros((nrow, ncol)) for t in terrains[:slots]], on_terrain


def _new_spec(sc: Scenario) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.option.timestep = sc.physics.timestep
    spec.option.integrator = (
        mujoco.mjtIntegrator.mjINT_RK4 if sc.physics.integrator == "rk4" else mujoco.mjtIntegrator.mjINT_EULER
    )
    return spec


def _add_ground(spec, sc: Scenario, terrains: list[np.ndarray | None] | None, origins: np.ndarray) -> None:
    """The plane everywhere (outside a terrain's [-4, 4] too) and, with terrains, each slot's
    terrain on it: the release's box columns (SPEC 3), or a height field with the same heights
    at the same points (terrain.form=hfield)."""
    spec.worldbody.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        contype=ALL_BITS,
        conaffinity=ALL_BITS,
        condim=sc.physics.condim,
    )
    if terrains is None:
        return
    t = sc.terrain
    for s, h in enumerate(terrains):
        ncol, nrow = t.resolution
        if h is None:
            raise ValueError(f"terrains[{s}]: missing (a slot on terrain needs its heights)")
        if h.shape != (nrow, ncol):
            raise ValueError(f"terrains[{s}]: shape {h.shape}, expected {(nrow, ncol)}")
        if t.form == "boxes":
            _add_box_columns(spec, sc, s, h, origins[s])
            continue
        z, elevation = hfield_layout(h)
        spec.add_hfield(
            name=f"s{s}_terrain",
            size=[t.half_size[0], t.half_size[1], elevation, 0.1],
            nrow=nrow,
            ncol=ncol,
            userdata=[float(v) for v in h.ravel()],
        )
        spec.worldbody.add_geom(
            name=f"s{s}_ground",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname=f"s{s}_terrain",
            pos=[float(origins[s][0]), float(origins[s][1]), z],
            contype=_bit(s),
            conaffinity=_bit(s),
            condim=sc.physics.condim,
        )


class ColumnTemplate:
    """The plane and every slot's box columns of one (scenario, slots), in an MjSpec built once.

    MjSpec adds a geom in time that grows with the geoms already in the spec (a 3d population's
    21,600 columns: ~1.3 s, most of a generation's build), while setting a held geom's size and
    place is cheap and `MjSpec.copy` is linear. So the columns are added once, and each population
    starts from a copy taken after its heights were set: the spec that compiles is the one a
    build from scratch makes (tests/test_population_build.py compares every field of the two models)."""

    def __init__(self, sc: Scenario, slots: int):
        self.sc, self.slots = sc, slots
        self.spec = _new_spec(sc)
        origins = np.array([[0.0, s * slot_spacing(sc), 0.0] for s in range(slots)])
        _add_ground(self.spec, sc, None, origins)
        ncol, nrow = sc.terrain.resolution
        flat = np.zeros((nrow, ncol))
        self.columns = [_add_box_columns(self.spec, sc, s, flat, origins[s]) for s in range(slots)]
        self.layouts = [_column_layout(sc, origins[s]) for s in range(slots)]
        self.lock = threading.Lock()

    def spec_with(self, terrains: list[np.ndarray | None]) -> mujoco.MjSpec:
        """A new spec: the plane and the columns at these heights (one map per slot)."""
        if len(terrains) != self.slots or any(h is None for h in terrains):
            raise ValueError(f"terrains: need {self.slots} height maps, one per slot")
        with self.lock:
            for geoms, (places, hx, hy), h in zip(self.columns, self.layouts, terrains):
                assert h is not None
                for g, (x, y), half_h in zip(geoms, places, _column_half_heights(self.sc, h)):
                    g.size = [hx, hy, half_h]
                    g.pos = [x, y, half_h]
            return self.spec.copy()


_templates: dict[tuple[Scenario, int], ColumnTemplate] = {}
_templates_lock = threading.Lock()
TEMPLATES_KEPT = 4  # (scenario, slots) pairs a process keeps: a run uses one or two


def column_spec(sc: Scenario, terrains: list[np.ndarray | None]) -> mujoco.MjSpec:
    """`ColumnTemplate.spec_with` of this scenario and len(terrains) slots, the template made on
    first use and kept for the process (the oldest dropped beyond TEMPLATES_KEPT)."""
    key = (sc, len(terrains))
    with _templates_lock:
        template = _templates.get(key)
        if template is None:
            if len(_templates) >= TEMPLATES_KEPT:
                _templates.pop(next(iter(_templates)))
            template = _templates[key] = ColumnTemplate(sc, len(terrains))
    return template.spec_with(terrains)


def _index_maps(model: mujoco.MjModel, sc: Scenario, bodies, records: list[_SlotNames]):
    """(limb_body, node_active, joint_actuator, joint_active, box_body) of PopulationModel, by name."""

    def bid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    slots = len(records)
    nmax = max(len(r.limbs) for r in records)
    jmax = max(len(r.joints) for r in records)
    limb_body = np.full((slots, nmax), -1, dtype=np.int32)
    node_active = np.zeros((slots, nmax), dtype=bool)
    joint_actuator = np.full((slots, jmax), -1, dtype=np.int32)
    joint_active = np.zeros((slots, jmax), dtype=bool)
    box_body = np.zeros((slots, 2 if sc.rollout.state == "boxes" else 0), dtype=np.int32)
    for s, r in enumerate(records):
        n_real = bodies[s].num_nodes if bodies[s] is not None else 0
        for k, name in enumerate(r.limbs):
            limb_body[s, k] = bid(name)
            node_active[s, k] = k < n_real
        for j, jn in enumerate(r.joints):
            node_idx = jn.rsplit("j", 1)[1]
            joint_actuator[s, j] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"s{s}_a{node_idx}")
            joint_active[s, j] = r.active[j]
        for b, name in enumerate(r.boxes):
            box_body[s, b] = bid(name)
    return limb_body, node_active, joint_actuator, joint_active, box_body


def _coordinate_slots(model: mujoco.MjModel, limb_body: np.ndarray, node_active: np.ndarray, box_body: np.ndarray):
    """(qpos_slot, dof_slot, noise_qpos_adr, noise_dof_adr): the slot of every coordinate, and
    which coordinates get reset noise (the active bodies' hinges only, SPEC 3)."""
    body_slot = np.full(model.nbody, -1, dtype=np.int32)
    for s in range(limb_body.shape[0]):
        body_slot[limb_body[s][limb_body[s] >= 0]] = s
        body_slot[box_body[s]] = s
    qpos_slot = np.full(model.nq, -1, dtype=np.int32)
    dof_slot = np.full(model.nv, -1, dtype=np.int32)
    noise_q, noise_d = [], []
    active_bodies = set(limb_body[node_active].tolist())
    for j in range(model.njnt):
        b = model.jnt_bodyid[j]
        s = body_slot[b]
        qa, da = model.jnt_qposadr[j], model.jnt_dofadr[j]
        nq = {0: 7, 1: 4, 2: 1, 3: 1}[int(model.jnt_type[j])]
        ndof = {0: 6, 1: 3, 2: 1, 3: 1}[int(model.jnt_type[j])]
        qpos_slot[qa : qa + nq] = s
        dof_slot[da : da + ndof] = s
        if b in active_bodies and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            noise_q.append(qa)
            noise_d.append(da)
    return qpos_slot, dof_slot, np.array(noise_q, dtype=np.int32), np.array(noise_d, dtype=np.int32)


def _column_layout(sc: Scenario, origin: np.ndarray):
    """(x, y) of every box column, row by row, and its half-sizes (hx, hy): one column per sample
    point, half-size (hx / ncol, hy / nrow, h / 2) (2d: 1/15 x 0.25, one row at y = 0; 3d:
    2/15 x 2/15)."""
    t = sc.terrain
    xs, ys = terrain_points(sc)
    ncol, nrow = t.resolution
    hx = t.half_size[0] / ncol
    hy = t.half_size[1] if t.kind == "gauss1d" else t.half_size[1] / nrow
    row_y = [0.0] if t.kind == "gauss1d" else [float(y) for y in ys]
    places = [(float(origin[0] + x), float(origin[1] + y)) for y in row_y for x in xs]
    return places, hx, hy


def _column_half_heights(sc: Scenario, h: np.ndarray) -> list[float]:
    """Half-heights of the columns, row by row (2d: the one row); a zero-height column stays a
    valid box."""
    rows = h[:1] if sc.terrain.kind == "gauss1d" else h
    return np.maximum(rows.ravel() / 2.0, 1e-9).tolist()


def _add_box_columns(spec, sc: Scenario, slot: int, h: np.ndarray, origin: np.ndarray) -> list:
    """The release's terrain: a static box column per sample point, standing on z = 0; -> the
    geoms, row by row."""
    places, hx, hy = _column_layout(sc, origin)
    ncol = sc.terrain.resolution[0]
    geoms = []
    for k, ((x, y), half_h) in enumerate(zip(places, _column_half_heights(sc, h))):
        geoms.append(
            spec.worldbody.add_geom(
                name=f"s{slot}_col{k // ncol}_{k % ncol}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[hx, hy, half_h],
                pos=[x, y, half_h],
                contype=_bit(slot),
                conaffinity=_bit(slot),
                condim=sc.physics.condim,
            )
        )
    return geoms


def _explicit_pairs(spec, sc: Scenario, bodies, use_terrain: bool, pad: bool) -> None:
    """Replace the per-slot bits by explicit pairs: a slot's limbs with each other (not parent-
    child, not excluded), each limb and box with the ground plane and the slot's terrain, boxes
    with each other. Padded to the most pairs a slot can have with pairs between two far-apart
    inert geoms, so npair is constant."""
    for g in spec.geoms:
        g.contype, g.conaffinity = 0, 0
    mfr = max(sc.physics.friction, 1.0)  # MuJoCo mixes frictions by max; ground keeps 1.0
    nmax = sc.morphology.max_nodes
    nbox = 2 if sc.rollout.state == "boxes" else 0
    grounds = 2 if use_terrain else 1
    most = nmax * (nmax - 1) // 2 - (nmax - 1) + grounds * nmax + nbox * (nmax + grounds) + (1 if nbox else 0)
    if pad:
        far = spec.worldbody.add_body(name="pair_pad", pos=[0.0, 0.0, -1000.0])
        far.add_geom(
            name="pair_pad_a",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.01, 0, 0],
            contype=0,
            conaffinity=0,
            pos=[0.0, 0.0, 0.0],
        )
        far.add_geom(
            name="pair_pad_b",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.01, 0, 0],
            contype=0,
            conaffinity=0,
            pos=[0.0, 0.0, 10.0],
        )

    def pair(a, b, friction):
        spec.add_pair(
            geomname1=a, geomname2=b, condim=sc.physics.condim, friction=[friction, friction, 0.005, 0.0001, 0.0001]
        )

    excluded = set(structural_excludes(sc.name)) | ({(0, 1)} if sc.morphology.root == "fixed_base" else set())
    static_root = sc.morphology.root == "fixed_base"  # a welded base never touches the static ground
    for s, body in enumerate(bodies):
        p = f"s{s}_"
        ground = ["ground"] + ([f"{p}ground"] if use_terrain else [])
        count = 0
        n = body.num_nodes if body is not None else 0
        for i in range(n):
            for j in range(i + 1, n):
                if body.nodes[j].parent != i and body.nodes[i].parent != j and (i, j) not in excluded:
                    pair(f"{p}g{i}", f"{p}g{j}", sc.physics.friction)
                    count += 1
            for gname in ground if not (static_root and i == 0) else ():
                pair(f"{p}g{i}", gname, mfr)
                count += 1
        for bi in range(nbox):
            for gname in ground:
                pair(f"{p}boxg{bi}", gname, mfr)
                count += 1
            for i in range(n):
                pair(f"{p}boxg{bi}", f"{p}g{i}", max(sc.physics.friction, BOX_FRICTION[0]))
                count += 1
        if nbox:
            pair(f"{p}boxg0", f"{p}boxg1", BOX_FRICTION[0])
            count += 1
        while pad and count < most:
            pair("pair_pad_a", "pair_pad_b", 1.0)
            count += 1


def body_model(
    body: Morphology, sc: Scenario, *, terrain: np.ndarray | None = None, flat: bool = True
) -> PopulationModel:
    """A single body, unpadded, on flat ground (or its own terrain with flat=False)."""
    return build_population([body], sc, terrains=[terrain], flat=flat, pad=False)


def body_mjcf(body: Morphology, sc: Scenario, *, terrain: np.ndarray | None = None, flat: bool = True) -> str:
    """MJCF text of one body alone; loadable by `mujoco.MjModel.from_xml_string`."""
    return body_model(body, sc, terrain=terrain, flat=flat).spec.to_xml()
