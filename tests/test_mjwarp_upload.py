"""`tame_warp.mjwarp_upload` gives mujoco_warp's own Model and Data, on the Warp CPU device.

Reference: upstream `mujoco_warp.put_model` / `make_data` on the same MjModel. Populations of
3 hand-made bodies on the release's box columns, 2d and 3d, with parent-child pairs (which
MuJoCo drops), a limb crossing another (touching centre lines: SPEC 2 accepts them) and bodies
of different depths (so their contact Jacobian rows have different non-zero counts)."""

import dataclasses
import warnings

import mujoco
import mujoco_warp as mjw
import numpy as np
import pytest
import warp as wp

from tame_warp import mjwarp_upload, scene
from tame_warp.morphology import Joint, Morphology, Node
from tame_warp.scenarios import load_scenario
from tame_warp.sim import init_warp

# upstream fills these over every geom pair; here they hold the candidate pairs (module docstring:
# under the NXN broadphase the step reads only their filtered subsets)
FULL_TRIANGLE = {"nxn_geom_pair", "nxn_pairid"}


def hinge(limit=50.0, gear=60.0, axis="hinge_y"):
    return Joint(axis, limit, gear)


def chain(scenario: str, depth: int) -> Morphology:
    """A root and `depth` limbs, each hanging off the previous one's end."""
    nodes = [Node(-1, np.array([0.3, 0.0, 0.0]), 0.05, 0.0, None)]
    for i in range(depth):
        nodes.append(Node(i, np.array([0.2, 0.0, -0.15]), 0.04, 1.0, hinge()))
    return Morphology(scenario, nodes)


def crossed(scenario: str) -> Morphology:
    """Three legs off one torso; the third leg's centre line crosses the second's (from their
    common torso point one goes down-forward, the other down-back and then forward across)."""
    return Morphology(
        scenario,
        [
            Node(-1, np.array([0.6, 0.0, 0.0]), 0.05, 0.0, None),
            Node(0, np.array([0.25, 0.0, -0.35]), 0.045, 0.5, hinge()),
            Node(0, np.array([-0.25, 0.0, -0.35]), 0.045, 0.9, hinge()),
            Node(0, np.array([0.0, 0.0, -0.4]), 0.04, 0.0, hinge(axis="hinge_z" if scenario == "3d" else "hinge_y")),
        ],
    )


def population(scenario: str):
    sc = load_scenario(scenario)
    bodies = [chain(scenario, 1), chain(scenario, 5), crossed(scenario)]
    rng = np.random.default_rng(7)
    return scene.build_population(bodies, sc, terrains=[scene.sample_terrain(sc, rng) for _ in bodies])


def fields(obj, prefix=""):
    """Every field of a mujoco_warp Model (Option and the other nested dataclasses flattened), arrays as numpy."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            out.update(fields(v, f"{prefix}{f.name}."))
        elif isinstance(v, wp.array):
            out[prefix + f.name] = v.numpy()
        elif isinstance(v, tuple) and v and isinstance(v[0], wp.array):
            out[prefix + f.name] = tuple(a.numpy() for a in v)
        else:
            out[prefix + f.name] = v
    return out


def same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, tuple) and a and isinstance(a[0], np.ndarray):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return bool(np.all(a == b))


@pytest.fixture(scope="module", params=["2d", "3d"])
def pm(request):
    init_warp()
    return population(request.param)


def test_the_populations_have_what_the_filters_drop(pm):
    m = pm.model
    ga, gb = np.triu_indices(m.ngeom, k=1)
    body_a, body_b = m.geom_bodyid[ga], m.geom_bodyid[gb]
    share = ((m.geom_contype[ga] & m.geom_conaffinity[gb]) | (m.geom_contype[gb] & m.geom_conaffinity[ga])) != 0
    parent_child = (m.body_parentid[body_a] == body_b) | (m.body_parentid[body_b] == body_a)
    assert (share & parent_child & (body_a != 0) & (body_b != 0)).sum() >= 6  # limb-on-limb joints
    assert (share & (body_a == 0) & (body_b == 0)).sum() > 1000  # columns with each other and the plane
    assert not share[(m.geom_contype[ga] == 0) & (m.geom_contype[gb] == 0)].any()  # parked geoms collide with none


def test_model_equals_upstream_in_every_field(pm):
    with wp.ScopedDevice("cpu"):
        ours, theirs = fields(mjwarp_upload.put_model(pm.model)), fields(mjw.put_model(pm.model))
    assert ours.keys() == theirs.keys() and len(ours) > 500
    differ = {k for k in ours if not same(ours[k], theirs[k])}
    assert differ == FULL_TRIANGLE
    n = pm.model.ngeom
    assert theirs["nxn_geom_pair"].shape[0] == n * (n - 1) // 2
    kept = ours["nxn_geom_pair_filtered"]
    assert 0 < kept.shape[0] < ours["nxn_geom_pair"].shape[0] < n * (n - 1) // 2
    assert ours["opt.broadphase"] == mjw.BroadphaseType.NXN


def test_candidates_are_a_superset_found_bit_by_bit(pm):
    m = pm.model
    g1, g2 = mjwarp_upload.candidate_pairs(m)
    assert np.all(g1 < g2) and np.all(np.diff(g1 * m.ngeom + g2) > 0)
    with wp.ScopedDevice("cpu"):
        kept = mjw.put_model(m).nxn_geom_pair_filtered.numpy()
    key = set((g1 * m.ngeom + g2).tolist())
    assert all(int(a) * m.ngeom + int(b) in key for a, b in kept)
    # linear in what can collide: the candidates are within 2x of what upstream keeps
    assert len(g1) < 2 * len(kept)


def test_forty_steps_are_bit_identical_with_either_model(pm):
    m = pm.model
    rng = np.random.default_rng(3)
    ctrl = rng.uniform(-1, 1, size=(4, m.nu)).astype(np.float32)
    runs = []
    with wp.ScopedDevice("cpu"):
        for model in (mjwarp_upload.put_model(m), mjw.put_model(m)):
            d = mjw.make_data(m, nworld=4, nconmax=256, njmax=1024)
            wp.copy(d.ctrl, wp.array(ctrl))
            for _ in range(40):
                mjw.step(model, d)
            runs.append((d.qpos.numpy(), d.qvel.numpy(), int(d.nacon.numpy()[0])))
    assert runs[0][2] > 0  # bodies touch the columns and each other
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert np.abs(runs[0][0] - m.qpos0).max() > 1e-3


def test_data_non_zeros_equal_upstream_on_bodies_of_different_depths():
    init_warp()
    sc = load_scenario("3d")
    counts = []
    with wp.ScopedDevice("cpu"):
        for depth in (1, 6):
            rng = np.random.default_rng(0)
            pm = scene.build_population(
                [chain("3d", depth), chain("3d", 1)], sc, slots=3, terrains=[scene.sample_terrain(sc, rng)] * 2
            )
            m = pm.model
            assert m.nv > 32  # sparse: upstream estimates the non-zeros
            ours = mjwarp_upload.make_data(m, 2, nconmax=64, njmax=256)
            theirs = mjw.make_data(m, nworld=2, nconmax=64, njmax=256)
            assert ours.njmax_nnz == theirs.njmax_nnz
            # the deepest limb's contact: free joint (6) + one hinge per limb on its chain
            assert mjwarp_upload.max_contact_nnz(m) == 6 + depth
            counts.append(ours.njmax_nnz)
    assert counts[0] < counts[1]


def test_another_mujoco_warp_falls_back_to_upstream_with_one_warning(monkeypatch, pm):
    monkeypatch.setitem(mjwarp_upload.UPSTREAM_SOURCE, "io.put_model", "0" * 64)
    monkeypatch.setattr(mjwarp_upload, "_checked", None)
    with warnings.catch_warnings(record=True) as caught, wp.ScopedDevice("cpu"):
        warnings.simplefilter("always")
        model = mjwarp_upload.put_model(pm.model)
        mjwarp_upload.make_data(pm.model, 1, nconmax=32, njmax=64)
    said = [w for w in caught if "mjwarp_upload" in str(w.message)]
    assert len(said) == 1 and "io.put_model" in str(said[0].message)
    n = pm.model.ngeom
    assert model.nxn_geom_pair.shape[0] == n * (n - 1) // 2  # upstream's own, full triangle


def test_models_with_explicit_pairs_go_to_upstream():
    m = mujoco.MjModel.from_xml_string("""<mujoco><worldbody><geom name="floor" type="plane" size="5 5 .1"/>
      <body pos="0 0 .2"><freejoint/><geom name="ball" size=".1"/></body></worldbody>
      <contact><pair geom1="floor" geom2="ball"/></contact></mujoco>""")
    assert not mjwarp_upload.handled(m)
    init_warp()
    with wp.ScopedDevice("cpu"):
        model = mjwarp_upload.put_model(m)
    assert model.nxn_geom_pair.shape[0] == 1 and model.nxn_pairid.numpy()[0, 0] == 0


def test_one_way_bits_match_upstream():
    """contype of one geom meeting conaffinity of the other, each way round, static and moving
    (our populations set both bits alike, so they never show this)."""
    m = mujoco.MjModel.from_xml_string("""<mujoco><worldbody>
      <geom name="floor" type="plane" size="5 5 .1" contype="1" conaffinity="0"/>
      <geom name="wall" type="box" pos="1 0 .5" size=".1 1 .5" contype="0" conaffinity="2"/>
      <geom name="post" type="box" pos="-1 0 .5" size=".1 .1 .5" contype="4" conaffinity="4"/>
      <body pos="0 0 .3"><freejoint/><geom name="a" size=".1" contype="2" conaffinity="1"/>
        <body pos=".3 0 0"><joint type="hinge" axis="0 1 0"/><geom name="b" size=".1" contype="0" conaffinity="1"/>
          <body pos=".3 0 0"><joint type="hinge" axis="0 1 0"/><geom name="c" size=".1" contype="8" conaffinity="0"/></body>
        </body></body>
      <body pos="0 2 .3"><freejoint/><geom name="d" size=".1" contype="0" conaffinity="8"/></body>
    </worldbody></mujoco>""")
    init_warp()
    with wp.ScopedDevice("cpu"):
        ours, theirs = fields(mjwarp_upload.put_model(m)), fields(mjw.put_model(m))
    assert {k for k in ours if not same(ours[k], theirs[k])} <= FULL_TRIANGLE
    kept = {tuple(p) for p in theirs["nxn_geom_pair_filtered"].tolist()}
    # floor (contype 1) with a and b (conaffinity 1); wall (conaffinity 2) with a (contype 2); c with d (8)
    assert kept == {(0, 3), (0, 4), (1, 3), (5, 6)}


def test_too_many_kept_pairs_for_nxn_upload_upstreams_model(monkeypatch, pm):
    """Upstream picks a SAP broadphase at NXN_PAIR_LIMIT kept pairs, and SAP reads the full
    triangle: then the upload is upstream's own (shown with the limit lowered below this model's)."""
    with wp.ScopedDevice("cpu"):
        kept = mjwarp_upload.put_model(pm.model).nxn_geom_pair_filtered.shape[0]
        monkeypatch.setattr(mjwarp_upload, "NXN_PAIR_LIMIT", kept)
        model = mjwarp_upload.put_model(pm.model)
    n = pm.model.ngeom
    assert model.nxn_geom_pair.shape[0] == n * (n - 1) // 2
