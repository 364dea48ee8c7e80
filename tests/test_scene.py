"""Population model: one MjModel, per-slot collisions only, padded constant sizes, inert padding."""

import mujoco
import numpy as np
import pytest
from bodies import arm, walker

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.scenarios import load_scenario


def _population(name, seed, n=24):
    sc = load_scenario(name)
    rng = np.random.default_rng(seed)
    bodies = [M.sample(sc, rng) for _ in range(n)]
    terr = [scene.sample_terrain(sc, rng) for _ in bodies]
    return sc, bodies, scene.build_population(bodies, sc, slots=n, terrains=terr)


@pytest.mark.parametrize("name", ["2d", pytest.param("3d", marks=pytest.mark.slow), "reach", "push", "cheetah"])
def test_two_populations_have_identical_sizes(name):
    _, b1, p1 = _population(name, 0)
    _, b2, p2 = _population(name, 1)
    assert [b.num_nodes for b in b1] != [b.num_nodes for b in b2] or name == "cheetah"
    assert p1.sizes() == p2.sizes()
    # a last, smaller batch in the same number of slots keeps the sizes too
    sc = load_scenario(name)
    p3 = scene.build_population(b1[:5], sc, slots=24, terrains=[scene.sample_terrain(sc, np.random.default_rng(2))] * 5)
    assert p3.sizes() == p1.sizes()


def _geom_slot(pm):
    m = pm.model
    out = np.full(m.ngeom, -1)
    for g in range(m.ngeom):
        bits = int(m.geom_contype[g])
        if bits and bits != scene.ALL_BITS:
            out[g] = bits.bit_length() - 1
    return out


@pytest.mark.parametrize("name", ["2d", "3d", "push"])
def test_no_contact_between_bodies_during_random_rollout(name):
    sc, bodies, pm = _population(name, 3)
    m = pm.model
    d = mujoco.MjData(m)
    slot = _geom_slot(pm)
    rng = np.random.default_rng(0)
    ctrl = rng.uniform(-1, 1, size=(sc.rollout.steps, m.nu)) * pm.actuator_active
    touched = 0
    for t in range(sc.rollout.steps):
        d.ctrl[:] = ctrl[t]
        mujoco.mj_step(m, d)
        if d.ncon:
            g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
            s1, s2 = slot[g1], slot[g2]
            both = (s1 >= 0) & (s2 >= 0)  # the shared ground plane (-1) touches every slot
            assert np.all(s1[both] == s2[both]), "contact between two different bodies"
            touched += d.ncon
    assert touched > 0  # bodies did touch their ground / each other, so the check saw contacts


def test_padding_is_inert():
    """A body alone (unpadded) and the same body in slot 3 of a padded population move alike."""
    sc = load_scenario("2d")
    body = walker()
    terr = scene.sample_terrain(sc, np.random.default_rng(4))
    alone = scene.build_population([body], sc, terrains=[terr], pad=False)
    others = [walker() for _ in range(5)]
    padded = scene.build_population(others[:3] + [body] + others[3:], sc, slots=8, terrains=[terr] * 6)
    assert padded.model.nbody > alone.model.nbody
    steps = 200
    rng = np.random.default_rng(1)
    lab = rng.uniform(-1, 1, size=(steps, body.num_joints))

    def run(pm, slot):
        m = pm.model
        d = mujoco.MjData(m)
        act = pm.joint_actuator[slot, : body.num_joints]
        for t in range(steps):
            d.ctrl[:] = 0
            d.ctrl[act] = lab[t]
            mujoco.mj_step(m, d)
        mujoco.mj_kinematics(m, d)
        return d.xipos[pm.limb_body[slot, : body.num_nodes]] - pm.slot_origin[slot]

    a, b = run(alone, 0), run(padded, 3)
    assert np.abs(a - b).max() < 1e-6
    # the body moved by far more than that tolerance, so agreeing within it means something
    m = alone.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    rest = d.xipos[alone.limb_body[0, : body.num_nodes]] - alone.slot_origin[0]
    assert np.abs(a - rest).max() > 0.05


def test_arm_base_and_boxes():
    sc = load_scenario("push")
    pm = scene.build_population([arm("push")], sc, slots=2)
    d = mujoco.MjData(pm.model)
    mujoco.mj_forward(pm.model, d)
    root = pm.limb_body[0, 0]
    assert np.allclose(d.xpos[root], [0.0, 0.0, scene.ARM_BASE_Z])
    # SPEC 3 "Push scenario": body frames on the floor, geom centres 0.1 up, 8 kg, slides x, y, z
    assert np.allclose(d.xpos[pm.box_body[0]], [[0.9, 0.65, 0.0], [0.9, -0.65, 0.0]])
    assert np.allclose(d.xipos[pm.box_body[0]], [[0.9, 0.65, 0.1], [0.9, -0.65, 0.1]])
    m = pm.model
    for b in pm.box_body[0]:
        assert m.body_mass[b] == pytest.approx(8.0)
        types = m.jnt_type[m.body_jntadr[b] : m.body_jntadr[b] + m.body_jntnum[b]]
        assert list(types) == [mujoco.mjtJoint.mjJNT_SLIDE] * 3
        z = m.body_jntadr[b] + 2
        assert m.jnt_limited[z] and np.allclose(m.jnt_range[z], [-0.02, 0.02])
    # the base is welded (no joint); link 1 hinges about z at the base's end, (0.001, 0, 0.1)
    assert m.body_jntnum[root] == 0 and m.body_weldid[root] == 0
    link1 = pm.limb_body[0, 1]
    assert np.allclose(d.xpos[link1], [0.001, 0.0, 0.1])
    assert m.jnt_type[m.body_jntadr[link1]] == mujoco.mjtJoint.mjJNT_HINGE
    assert np.allclose(m.jnt_axis[m.body_jntadr[link1]], [0, 0, 1])


def test_single_body_mjcf_loads():
    for name, body in [("2d", walker()), ("reach", arm())]:
        xml = scene.body_mjcf(body, load_scenario(name))
        m = mujoco.MjModel.from_xml_string(xml)
        assert m.nu == body.num_joints
        assert np.allclose(sorted(m.actuator_gear[:, 0]), sorted(n.joint.gear for n in body.nodes if n.joint))


def test_terrain_heights():
    for name, peak in [("2d", 0.2), ("3d", 0.25)]:
        sc = load_scenario(name)
        h = scene.sample_terrain(sc, np.random.default_rng(0))
        ncol, nrow = sc.terrain.resolution
        assert h.shape == (nrow, ncol)
        assert h.min() > 0.0 and h.max() == pytest.approx(peak)  # absolute heights, SPEC 3
        if name == "2d":
            assert np.allclose(h[0], h[-1])  # 1-D terrain: constant across y
    assert scene.sample_terrain(load_scenario("reach"), np.random.default_rng(0)) is None


def test_slot_limit_is_an_error():
    with pytest.raises(ValueError, match="slots"):
        scene.build_population([walker()], load_scenario("2d"), slots=31)


def test_explicit_pairs_mode_is_the_same_physics():
    sc = load_scenario("2d", ["terrain.form=hfield"])  # explicit pairs are for the height field
    rng = np.random.default_rng(0)
    bodies = [M.sample(sc, rng) for _ in range(3)]
    terr = [scene.sample_terrain(sc, rng) for _ in bodies]
    out = {}
    for mode in ("bits", "pairs"):
        pm = scene.build_population(bodies, sc, terrains=terr, collision=mode)
        m = pm.model
        d = mujoco.MjData(m)
        for _ in range(150):
            mujoco.mj_step(m, d)
        out[mode] = (d.qpos.copy(), d.ncon, m.npair, int(m.geom_contype.max()))
    assert out["bits"][2] == 0 and out["pairs"][3] == 0 and out["pairs"][2] > 0
    assert out["bits"][1] > 0 and out["bits"][1] == out["pairs"][1]
    assert np.allclose(out["bits"][0], out["pairs"][0], atol=1e-9)
    # npair is padded to a constant, whatever the trees
    other = [M.sample(sc, np.random.default_rng(9)) for _ in range(3)]
    assert scene.build_population(other, sc, terrains=terr, collision="pairs").model.npair == out["pairs"][2]
