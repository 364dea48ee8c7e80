"""The experiment's physics against references written by hand from the SPEC (sections 2-3).

Each reference is plain MuJoCo on an MJCF typed out here: start pose, contacts, terrain heights,
the arm base, the push boxes, and final `xpos` after primitive episodes that start at rest.
Nothing here uses tame_warp's scene builder for the reference side.
"""

import math

import mujoco
import numpy as np
import pytest
from bodies import arm

from tame_warp import rollout, scene
from tame_warp.morphology import Joint, Morphology, Node
from tame_warp.morphology.tree import ARM_BASE_EXTENT, ARM_BASE_RADIUS
from tame_warp.scenarios import load_scenario


def hand_2d() -> Morphology:
    """Torso (0.4, 0, 0.1); leg 1 from its end, down-back; leg 2 from 0.25 along it, down-forward;
    a foot on leg 1 pointing back. Lowest centre-line end point: leg 1's end, z = 0.1 - 0.35 = -0.25,
    and the foot's end: -0.25 - 0.05 = -0.30 (the lowest)."""
    return Morphology(
        "2d",
        [
            Node(-1, np.array([0.4, 0.0, 0.1]), 0.05, 0.0, None),
            Node(0, np.array([-0.1, 0.0, -0.35]), 0.05, 1.0, Joint("hinge_y", 45.0, 60.0)),
            Node(0, np.array([0.15, 0.0, -0.3]), 0.04, 0.25, Joint("hinge_y", 60.0, 80.0)),
            Node(1, np.array([-0.25, 0.0, -0.05]), 0.045, 1.0, Joint("hinge_y", 35.0, 55.0)),
        ],
    )


# start z = 0.1 - min_z = 0.1 + 0.30 = 0.40 on flat ground; +0.16 on a terrain
HAND_2D_XML = """
<mujoco>
  <option timestep="0.01"/>
  <worldbody>
    <geom type="plane" size="0 0 0.05" condim="3"/>
    <body pos="0 0 0.4">
      <joint type="slide" axis="1 0 0"/>
      <joint type="slide" axis="0 0 1"/>
      <joint type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0.1" size="0.05" condim="3" friction="0.6 0.005 0.0001"/>
      <body pos="0.4 0 0.1">
        <joint name="j1" type="hinge" axis="0 1 0" range="-45 45" limited="true" damping="3.5" armature="0.2" stiffness="100"/>
        <geom type="capsule" fromto="0 0 0 -0.1 0 -0.35" size="0.05" condim="3" friction="0.6 0.005 0.0001"/>
        <body pos="-0.1 0 -0.35">
          <joint name="j3" type="hinge" axis="0 1 0" range="-35 35" limited="true" damping="3.5" armature="0.2" stiffness="100"/>
          <geom type="capsule" fromto="0 0 0 -0.25 0 -0.05" size="0.045" condim="3" friction="0.6 0.005 0.0001"/>
        </body>
      </body>
      <body pos="0.1 0 0.025">
        <joint name="j2" type="hinge" axis="0 1 0" range="-60 60" limited="true" damping="3.5" armature="0.2" stiffness="100"/>
        <geom type="capsule" fromto="0 0 0 0.15 0 -0.3" size="0.04" condim="3" friction="0.6 0.005 0.0001"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" gear="60" ctrlrange="-1 1" ctrllimited="true"/>
    <motor joint="j2" gear="80" ctrlrange="-1 1" ctrllimited="true"/>
    <motor joint="j3" gear="55" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
"""


def _cos_ctrl(label: int, t: int) -> float:
    f = (2 * math.pi / 60, 2 * math.pi / 30)[label // 2]
    phi = (0.0, math.pi)[label % 2]
    return math.cos(f * t + phi)


def _hand_rollout(xml: str, labels_by_actuator, steps: int, ctrl_of, body_names=None):
    """Fresh MjData, ctrl set before every mj_step, mj_forward after the last: final xpos."""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    for t in range(steps):
        d.ctrl[:] = [ctrl_of(lab, t) for lab in labels_by_actuator]
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    return m, d


def test_2d_start_pose_and_final_xpos_match_a_hand_written_mjcf():
    sc = load_scenario("2d")
    body = hand_2d()
    assert scene.start_height(body, sc) == pytest.approx(0.40)
    assert scene.start_height(body, sc, on_terrain=True) == pytest.approx(0.56)
    labels = np.array([[0, 3, 1], [2, 2, 0], [1, 0, 3]])  # (episodes, joints) in node order 1, 2, 3
    r = rollout.collect([body], sc, 3, np.random.default_rng(0), backend="native", labels=[labels], flat=True)
    for e in range(3):
        # the hand MJCF's actuators are j1, j2, j3 = node order
        m, d = _hand_rollout(HAND_2D_XML, labels[e], sc.rollout.steps, _cos_ctrl)
        # hand body order: world, torso, leg 1, foot (node 3), leg 2 -> node order 0, 1, 2, 3
        want = d.xpos[[1, 2, 4, 3]]
        assert np.abs(r.states[0][e] - want).max() < 1e-9  # the same model, step by step
        assert r.valid[0][e]
    # the episodes moved: final states differ between labels
    assert np.abs(r.states[0][0] - r.states[0][1]).max() > 1e-2


def test_primitive_episodes_start_at_rest():
    """No reset noise in primitive episodes (SPEC 3): two calls with different seeds and the same
    labels end at the same place, bit for bit."""
    sc = load_scenario("2d")
    labels = [np.array([[0, 1, 2]])]
    a = rollout.collect([hand_2d()], sc, 1, np.random.default_rng(1), backend="native", labels=labels, flat=True)
    b = rollout.collect([hand_2d()], sc, 1, np.random.default_rng(2), backend="native", labels=labels, flat=True)
    assert np.array_equal(a.states[0], b.states[0])


def test_states_are_limb_start_points():
    """s_T is xpos (body frame origins = limb start points), not the centre of mass: at rest
    (zero steps of motion is not allowed, so compare the model's rest pose)."""
    sc = load_scenario("2d")
    pm = scene.body_model(hand_2d(), sc)
    d = mujoco.MjData(pm.model)
    mujoco.mj_forward(pm.model, d)
    starts = hand_2d().starts() + np.array([0.0, 0.0, 0.40])
    assert np.allclose(d.xpos[pm.limb_body[0]], starts)
    assert not np.allclose(d.xipos[pm.limb_body[0]], starts)


def test_terrain_surface_has_the_release_heights_at_its_points():
    sc = load_scenario("2d", ["terrain.form=hfield"])  # the height field option: same heights, same points
    h = scene.sample_terrain(sc, np.random.default_rng(3))
    xs = np.linspace(-4.0, 4.0, 60)  # the release's points
    pm = scene.build_population([hand_2d()], sc, terrains=[h], pad=False)
    m, d = pm.model, mujoco.MjData(pm.model)
    mujoco.mj_forward(m, d)
    geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "s0_ground")
    top = 1.0
    for i in range(0, 60, 7):
        dist = mujoco.mj_rayHfield(m, d, geom, np.array([xs[i], 0.0, top]), np.array([0.0, 0.0, -1.0]))
        assert top - dist == pytest.approx(h[0, i], abs=1e-6)
    # the release's heights: 0.2 * S / max S, S a sum of normalised pdfs (narrow bumps taller)
    assert h.max() == pytest.approx(0.2) and h.min() > 0
    # outside [-4, 4] the plane (z = 0) carries the body
    plane = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    assert m.geom_type[plane] == mujoco.mjtGeom.mjGEOM_PLANE


def _columns(m: mujoco.MjModel, slot: int) -> list[int]:
    return [
        g
        for g in range(m.ngeom)
        if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith(f"s{slot}_col")
    ]


@pytest.mark.parametrize("name", ["2d", "3d"])
def test_box_columns_are_the_release_terrain(name):
    """SPEC 3: one static box per sample point, standing on z = 0. 2d: 60 columns at
    x_i = -4 + 8 i / 59, half-size (4/60, 0.25, h_i / 2) = (1/15, 0.25, h_i / 2); 3d: 30 x 30 at
    (-4 + 8 c / 29, -4 + 8 r / 29), half-size (4/30, 4/30, h / 2) = (2/15, 2/15, h / 2). Each slot's
    columns sit in its own slot, colliding only with that slot's body."""
    sc = load_scenario(name)
    assert sc.terrain.form == "boxes"
    rng = np.random.default_rng(5)
    terr = [scene.sample_terrain(sc, rng) for _ in range(2)]
    pm = scene.build_population([hand_2d() if name == "2d" else None] * 2, sc, terrains=terr)
    m = pm.model
    n = 60 if name == "2d" else 900
    for slot in range(2):
        cols = _columns(m, slot)
        assert len(cols) == n
        oy = pm.slot_origin[slot][1]
        assert oy == slot * scene.slot_spacing(sc)
        for k, g in enumerate(cols[:: 7 if name == "2d" else 97]):
            k *= 7 if name == "2d" else 97
            r, c = (0, k) if name == "2d" else divmod(k, 30)
            h = terr[slot][r, c]
            x = -4.0 + 8.0 * c / (59 if name == "2d" else 29)
            y = 0.0 if name == "2d" else -4.0 + 8.0 * r / 29
            half = (1 / 15, 0.25) if name == "2d" else (2 / 15, 2 / 15)
            assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX and m.geom_bodyid[g] == 0  # static
            np.testing.assert_allclose(m.geom_size[g], [half[0], half[1], h / 2], rtol=1e-12)
            np.testing.assert_allclose(m.geom_pos[g], [x, oy + y, h / 2], rtol=1e-12, atol=1e-12)
            assert m.geom_contype[g] == m.geom_conaffinity[g] == 1 << slot
            np.testing.assert_allclose(m.geom_friction[g], [1.0, 0.005, 0.0001])  # MuJoCo's default
    assert m.nhfield == 0


def _hand_columns_xml(h: np.ndarray) -> str:
    """The release's 2d terrain typed out from SPEC 3 alone: 60 boxes at linspace(-4, 4, 60)."""
    out = []
    for i in range(60):
        x = -4.0 + 8.0 * i / 59
        z = float(h[i]) / 2
        out.append(f'<geom type="box" size="{1 / 15!r} 0.25 {z!r}" pos="{x!r} 0 {z!r}" condim="3"/>')
    return "\n".join(out)


def test_a_body_on_the_release_columns_matches_a_hand_written_mjcf():
    """The hand body started on a terrain (0.56 = 0.40 + 0.16) over the release's columns, against
    plain MuJoCo on an MJCF with the columns written from the SPEC: the same final xpos."""
    sc = load_scenario("2d")
    h = scene.sample_terrain(sc, np.random.default_rng(3))
    xml = HAND_2D_XML.replace('<body pos="0 0 0.4">', '<body pos="0 0 0.56">').replace(
        '<geom type="plane" size="0 0 0.05" condim="3"/>',
        '<geom type="plane" size="0 0 0.05" condim="3"/>\n' + _hand_columns_xml(h[0]),
    )
    labels = np.array([[0, 3, 1], [2, 2, 0]])
    r = rollout.collect([hand_2d()], sc, 2, np.random.default_rng(0), backend="native", labels=[labels], terrains=[h])
    for e in range(2):
        m, d = _hand_rollout(xml, labels[e], sc.rollout.steps, _cos_ctrl)
        assert np.abs(r.states[0][e] - d.xpos[[1, 2, 4, 3]]).max() < 1e-9
        assert any(m.geom_type[d.contact.geom[k]].tolist().count(mujoco.mjtGeom.mjGEOM_BOX) for k in range(d.ncon))


def test_a_body_stands_on_the_columns():
    """On columns all 0.1 high (2 mm gaps, narrower than any limb) a body at rest settles with its
    lowest capsule surface on the tops: it touches columns only at z = 0.1, never the plane."""
    sc = load_scenario("2d")
    pm = scene.build_population([hand_2d()], sc, terrains=[np.full((2, 60), 0.1)], pad=False)
    m, d = pm.model, mujoco.MjData(pm.model)
    for _ in range(300):
        mujoco.mj_step(m, d)
    on_columns = 0
    for k in range(d.ncon):
        types = m.geom_type[d.contact.geom[k]].tolist()
        assert mujoco.mjtGeom.mjGEOM_PLANE not in types
        if mujoco.mjtGeom.mjGEOM_BOX in types:
            on_columns += 1
            assert d.contact.pos[k][2] == pytest.approx(0.1, abs=3e-3)  # half the penetration: a few mm
    assert on_columns > 0
    assert abs(d.qvel).max() < 1e-2  # at rest


def test_terrain_pdfs_are_normalised():
    """One bump: S is a normalised pdf, so h = 0.2 * pdf / max(pdf) at the points; with two bumps
    of different widths the narrow one is taller (peaks 1/(sd sqrt(2 pi)))."""
    sc = load_scenario("2d", ["terrain.count=2", "terrain.std_range=[0.2,0.8]"])

    class Fixed:
        """mean 2.0, sd 0.2, then mean -2.0, sd 0.8"""

        vals = iter([2.0, 0.2, -2.0, 0.8])

        def uniform(self, lo=0.0, hi=1.0, size=None):
            return next(self.vals)

    h = scene.sample_terrain(sc, Fixed())[0]
    xs = np.linspace(-4, 4, 60)
    s = np.exp(-0.5 * ((xs - 2) / 0.2) ** 2) / (0.2 * math.sqrt(2 * math.pi)) + np.exp(-0.5 * ((xs + 2) / 0.8) ** 2) / (
        0.8 * math.sqrt(2 * math.pi)
    )
    assert np.allclose(h, 0.2 * s / s.max())
    assert h[xs > 0].max() > 3 * h[xs < 0].max()


ARM_XML = """
<mujoco>
  <option timestep="0.01" integrator="RK4"/>
  <worldbody>
    <geom type="plane" size="0 0 0.05" condim="3"/>
    <body name="base" pos="0 0 0.1">
      <geom name="base" type="capsule" fromto="0 0 0 0.001 0 0" size="0.0699" condim="3" friction="0.7 0.005 0.0001"/>
      <body name="l1" pos="0.001 0 0">
        <joint name="j1" type="hinge" axis="0 0 1" range="-150 150" limited="true" damping="1" armature="1"/>
        <geom name="l1" type="capsule" fromto="0 0 0 0.5 0 0" size="0.05" condim="3" friction="0.7 0.005 0.0001"/>
        <body name="l2" pos="0.5 0 0">
          <joint name="j2" type="hinge" axis="0 0 1" range="-150 150" limited="true" damping="1" armature="1"/>
          <geom name="l2" type="capsule" fromto="0 0 0 0.5 0 0" size="0.05" condim="3" friction="0.7 0.005 0.0001"/>
          <body name="l3" pos="0.5 0 0">
            <joint name="j3" type="hinge" axis="0 0 1" range="-150 150" limited="true" damping="1" armature="1"/>
            <geom name="l3" type="capsule" fromto="0 0 0 0.4 0 0" size="0.05" condim="3" friction="0.7 0.005 0.0001"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact><exclude body1="base" body2="l1"/></contact>
  <actuator>
    <motor joint="j1" gear="75" ctrlrange="-1 1" ctrllimited="true"/>
    <motor joint="j2" gear="75" ctrlrange="-1 1" ctrllimited="true"/>
    <motor joint="j3" gear="75" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
"""
LEVELS = (-1.0, -0.5, 0.5, 1.0)


def test_arm_final_xpos_match_a_hand_written_mjcf():
    sc = load_scenario("reach")
    labels = np.array([[3, 0, 0], [0, 3, 2], [1, 1, 1]])
    r = rollout.collect([arm()], sc, 3, np.random.default_rng(0), backend="native", labels=[labels])
    for e in range(3):
        m, d = _hand_rollout(ARM_XML, labels[e], sc.rollout.steps, lambda lab, t: LEVELS[lab])
        assert np.abs(r.states[0][e] - d.xpos[1:5]).max() < 1e-9
    # the base is observed (constant) and link 1 starts at its end
    assert np.allclose(r.states[0][:, 0], [0.0, 0.0, 0.1]) and np.allclose(r.states[0][:, 1], [0.001, 0.0, 0.1])


def test_arm_base_blocks_links_that_fold_back_but_never_touches_link_1():
    """A short link 1 and a long link 2 folding back hard (-1 on link 2): link 2 sweeps over the
    base and is stopped by it. The base never touches link 1 (the Decision)."""
    sc = load_scenario("reach")
    body = Morphology(
        "reach",
        [
            Node(-1, np.array(ARM_BASE_EXTENT), ARM_BASE_RADIUS, 0.0, None),
            Node(0, np.array([0.12, 0.0, 0.0]), 0.05, 1.0, Joint("hinge_z", 90.0, 75.0)),
            Node(1, np.array([0.6, 0.0, 0.0]), 0.05, 1.0, Joint("hinge_z", 175.0, 79.0)),
        ],
    )
    pm = scene.body_model(body, sc)
    m, d = pm.model, mujoco.MjData(pm.model)
    g = {k: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"s0_g{k}") for k in range(3)}
    pairs = set()
    for _ in range(sc.rollout.steps):
        d.ctrl[:] = [0.0, 1.0]
        mujoco.mj_step(m, d)
        for c in d.contact[: d.ncon]:
            pairs.add(frozenset((int(c.geom1), int(c.geom2))))
    assert frozenset((g[0], g[2])) in pairs  # base blocks link 2
    assert frozenset((g[0], g[1])) not in pairs  # never link 1
    # without the base, link 2 would fold further: its hinge angle is held short of the limit
    assert abs(d.qpos[1]) < math.radians(175) - 0.1


def test_push_boxes():
    sc = load_scenario("push")
    labels = np.array([[3, 3, 3]])
    r = rollout.collect([arm("push")], sc, 1, np.random.default_rng(0), backend="native", labels=[labels])
    boxes = r.states[0][0]
    assert boxes.shape == (2, 3)
    # SPEC 3: the boxes keep MuJoCo's default friction (the release sets none); the arm's is 0.7
    m = scene.body_model(arm("push"), sc).model
    kinds = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g): m.geom_friction[g].tolist() for g in range(m.ngeom)}
    assert kinds["s0_boxg0"] == kinds["s0_boxg1"] == pytest.approx([1.0, 0.005, 0.0001])
    assert kinds["s0_g1"] == pytest.approx([0.7, 0.005, 0.0001])
    # body frames start at the floor under the box centres (0.9, +-0.65, 0): z stays within +-0.02
    assert np.all(np.abs(boxes[:, 2]) <= 0.02 + 1e-6)
