"""mujoco_warp's plane-capsule contact frames and its normals of capsules whose centre lines meet
are MuJoCo C's (tame_warp.mjwarp_fixes), on the Warp CPU device.

Reference: plain MuJoCo C on MJCFs written here: a capsule standing on a plane at a tilt (C aligns
the contact's first tangent with the capsule axis projected on the plane), and two capsules whose
centre lines cross (C's normal is then the axes' cross product, out of a planar body's plane)."""

import inspect

import mujoco
import numpy as np
import pytest

from tame_warp import mjwarp_fixes
from tame_warp.sim import BufferSizes, WarpSim


def tilted_capsule(tilt: float, heading: float = 0.7) -> mujoco.MjModel:
    ax = np.array([np.sin(tilt) * np.cos(heading), np.sin(tilt) * np.sin(heading), np.cos(tilt)])
    a, b = -0.2 * ax, 0.2 * ax
    # the lower end sphere (radius 0.1) 5 mm into the plane
    z = 0.2 * np.cos(tilt) + 0.1 - 0.005
    return mujoco.MjModel.from_xml_string(f"""<mujoco><worldbody><geom type="plane" size="5 5 0.1"/>
      <body pos="0 0 {z}"><freejoint/>
        <geom type="capsule" fromto="{a[0]} {a[1]} {a[2]} {b[0]} {b[1]} {b[2]}" size="0.1"/></body>
    </worldbody></mujoco>""")


def frames(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.ncon == 1
    sim = WarpSim(m, 1, BufferSizes(32, 64), "cpu")
    with sim.scope():
        sim.mjw.forward(sim.model, sim.data)
        assert int(sim.data.nacon.numpy()[0]) == 1
        warp_frame = sim.data.contact.frame.numpy()[0]
    return d.contact[0].frame.reshape(3, 3), warp_frame


@pytest.mark.parametrize("tilt_deg", [5.0, 20.0, 29.0, 40.0])
def test_plane_capsule_frames_are_mujoco_c_frames(tilt_deg):
    c, w = frames(tilted_capsule(np.radians(tilt_deg)))
    assert np.allclose(c[0], [0, 0, 1], atol=1e-6) and np.allclose(w[0], [0, 0, 1], atol=1e-6)
    # the same tangents, so the same friction pyramid (mujoco_warp 4.0.0 unpatched: (0, 1, 0)
    # below 30 degrees of tilt, C: the axis direction)
    assert np.allclose(w[1:], c[1:], atol=1e-5), (tilt_deg, c, w)


CROSSINGS = {  # capsule 1 (radius 0.05), capsule 2 (radius 0.04), as MJCF fromto
    "coplanar X": ("-0.3 0 0 0.3 0 0", "0.1 0 -0.2 0.1 0 0.2"),
    "coplanar X, tilted": ("-0.3 0 0 0.3 0 0.1", "0.2 0 -0.2 -0.1 0 0.25"),
    "3d X": ("-0.3 -0.1 0 0.3 0.1 0", "0 -0.3 -0.2 0 0.3 0.2"),
    "end on the line": ("-0.3 0 0 0.3 0 0", "0.1 0 0 0.1 0 0.4"),
    "0.1 mm apart": ("-0.3 0 0 0.3 0 0", "0.1 0 -0.2 0.1 0.0001 0.2"),  # not crossing: the closest-point normal
}


@pytest.mark.parametrize("name", list(CROSSINGS))
def test_capsules_whose_centre_lines_meet_get_mujoco_c_normals(name):
    a, b = CROSSINGS[name]
    m = mujoco.MjModel.from_xml_string(f"""<mujoco><option gravity="0 0 0"/><worldbody>
      <body><freejoint/><geom type="capsule" fromto="{a}" size="0.05"/></body>
      <body><freejoint/><geom type="capsule" fromto="{b}" size="0.04"/></body></worldbody></mujoco>""")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    sim = WarpSim(m, 1, BufferSizes(32, 64), "cpu")
    with sim.scope():
        sim.mjw.forward(sim.model, sim.data)
        n = int(sim.data.nacon.numpy()[0])
        assert n == d.ncon == 1
        normal, pos = sim.data.contact.frame.numpy()[0][0], sim.data.contact.pos.numpy()[0]
        dist = float(sim.data.contact.dist.numpy()[0])
    assert abs(dist - d.contact[0].dist) < 1e-6
    # 1e-3: float32's closest-point direction of centre lines 0.1 mm apart is good to ~2e-4
    # (unpatched mujoco_warp is off by order 1 in the crossing cases)
    assert np.allclose(normal, d.contact[0].frame[:3], atol=1e-3), (name, normal, d.contact[0].frame[:3])
    assert np.allclose(pos, d.contact[0].pos, atol=1e-5), (name, pos, d.contact[0].pos)


def test_the_patch_is_what_is_installed():
    assert mjwarp_fixes.align_with_mujoco_c()
    from mujoco_warp._src import collision_primitive

    assert collision_primitive.plane_capsule is mjwarp_fixes.plane_capsule_c_frames
    assert collision_primitive.capsule_capsule is mjwarp_fixes.capsule_capsule_c_normals
    assert "b_norm < AXIS_FLOOR" in inspect.getsource(mjwarp_fixes.plane_capsule_c_frames.func)
