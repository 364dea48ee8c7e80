"""Where mujoco_warp 4.0.0 steps a different physics from MuJoCo C, and the two places we align it.

Found by `tame_warp.divergence.step_agreement` (docs/rollouts.md "Parity"):

- Plane-capsule contact frames. On flat ground 129 of 200 sampled 3d bodies stepped differently
  from the same state by up to 1 m/s in one step, with the same contacts at the same depths.
  MuJoCo C aligns both contacts' first tangent with the capsule axis projected on the plane,
  however short that projection (measured: down to |projection| ~ 2e-7); mujoco_warp 4.0.0 does
  so only while the projection is at least 0.5 long and otherwise uses a fixed tangent. With the
  pyramidal friction cone (MuJoCo's default, the release's) the pyramid's edges follow the
  tangents, so a capsule within 30 degrees of vertical got a pyramid rotated about the normal.
  (2d bodies are unaffected: in their plane the fixed tangent and the axis are 90 degrees apart,
  which maps a 4-edge pyramid onto itself.) Replaced by the same function with C's rule (the
  fixed tangent only below 1e-6, float32's noise on a unit vector).
- Capsules whose centre lines meet. C's normal is then the axes' cross product (out of a planar
  body's plane); mujoco_warp's sphere-sphere step took (1, 0, 0) or float32 noise, an in-plane
  push of up to 49 m/s in one step. Wrapped: contacts within 1e-6 of depth r1 + r2 get C's normal.

`align_with_mujoco_c()` installs both before any collision kernel is built (`WarpSim` calls it).
It checks the source it replaces: on another mujoco_warp version it changes nothing and says so,
and `tests/test_mjwarp_fixes.py` shows whether the contacts agree with plain MuJoCo C.
"""

from __future__ import annotations

import inspect
import warnings
from typing import Tuple

import warp as wp
from mujoco_warp._src import collision_primitive, collision_primitive_core
from mujoco_warp._src.collision_primitive_core import capsule_capsule, mat23f, plane_sphere
from mujoco_warp._src.math import normalize_with_norm

REPLACED_LINE = "if b_norm < 0.5:"  # mujoco_warp 4.0.0's collision_primitive_core.plane_capsule
AXIS_FLOOR = wp.constant(1e-6)  # below this projection length the capsule is vertical to float32 precision
# centre lines closer than this meet, to float32 precision (C: float64's, ~1e-15)
CENTRE_FLOOR = wp.constant(1e-6)


@wp.func
def plane_capsule_c_frames(
    plane_normal: wp.vec3,
    plane_pos: wp.vec3,
    capsule_pos: wp.vec3,
    capsule_axis: wp.vec3,
    capsule_radius: float,
    capsule_half_length: float,
) -> Tuple[wp.vec2, mat23f, wp.mat33]:
    n = plane_normal
    axis = capsule_axis
    b, b_norm = normalize_with_norm(axis - n * wp.dot(n, axis))
    if b_norm < AXIS_FLOOR:
        if -0.5 < n[1] and n[1] < 0.5:
            b = wp.vec3(0.0, 1.0, 0.0)
        else:
            b = wp.vec3(0.0, 0.0, 1.0)
    c = wp.cross(n, b)
    frame = wp.mat33(n[0], n[1], n[2], b[0], b[1], b[2], c[0], c[1], c[2])
    segment = axis * capsule_half_length
    dist1, pos1 = plane_sphere(n, plane_pos, capsule_pos + segment, capsule_radius)
    dist2, pos2 = plane_sphere(n, plane_pos, capsule_pos - segment, capsule_radius)
    dist = wp.vec2(dist1, dist2)
    pos = mat23f(pos1[0], pos1[1], pos1[2], pos2[0], pos2[1], pos2[2])
    return dist, pos, frame


@wp.func
def capsule_capsule_c_normals(
    cap1_pos: wp.vec3,
    cap1_axis: wp.vec3,
    cap1_radius: float,
    cap1_half_length: float,
    cap2_pos: wp.vec3,
    cap2_axis: wp.vec3,
    cap2_radius: float,
    cap2_half_length: float,
) -> Tuple[wp.vec2, mat23f, mat23f]:
    dist, pos, normal = capsule_capsule(
        cap1_pos, cap1_axis, cap1_radius, cap1_half_length, cap2_pos, cap2_axis, cap2_radius, cap2_half_length
    )
    across = wp.cross(cap1_axis, cap2_axis)
    across_len = wp.length(across)
    for i in range(2):
        if dist[i] < CENTRE_FLOOR - (cap1_radius + cap2_radius) and across_len > AXIS_FLOOR:
            old = wp.vec3(normal[i, 0], normal[i, 1], normal[i, 2])
            centre1 = wp.vec3(pos[i, 0], pos[i, 1], pos[i, 2]) - old * (cap1_radius + 0.5 * dist[i])
            n = across / across_len
            p = centre1 + n * (cap1_radius + 0.5 * dist[i])
            for k in range(3):
                normal[i, k] = n[k]
                pos[i, k] = p[k]
    return dist, pos, normal


_applied = False


def align_with_mujoco_c() -> bool:
    """Make mujoco_warp's plane-capsule contact frames and its normals of capsules whose centre
    lines meet MuJoCo C's (idempotent). Must run before mujoco_warp builds its collision kernels
    (`sim.WarpSim` calls it). False where the installed mujoco_warp is not the one this was
    written against (nothing is changed then; the check reads plane_capsule, the changed line)."""
    global _applied
    if _applied:
        return True
    original = collision_primitive_core.plane_capsule
    if REPLACED_LINE not in inspect.getsource(original.func):
        warnings.warn(
            "tame_warp.mjwarp_fixes: mujoco_warp's plane_capsule is not 4.0.0's; its contact "
            "frames and crossing normals are left as they are (check tests/test_mjwarp_fixes.py)",
            stacklevel=2,
        )
        return False
    # the wrappers that call them resolve the names from collision_primitive's globals when its
    # kernels are generated, so replacing the module attributes is enough
    collision_primitive.plane_capsule = plane_capsule_c_frames
    collision_primitive.capsule_capsule = capsule_capsule_c_normals
    _applied = True
    return True
