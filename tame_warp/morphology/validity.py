"""Validity of limbs (SPEC section 2 "Limbs collide with each other"), with exact segment distances.

The release's rule is one-sided and checked only at the moment a limb is placed: a new limb (at
sampling or growth) or a node whose parameters were redrawn (mutation) is invalid if any point of
its centre line from ``min(1.4 r, L - 1e-5)`` past its start to its end comes closer than its own
radius ``r`` to another limb's centre line. The other limbs are the ones already placed: every
limb of the body so far at sampling and growth; every limb except the node's own children at a
redraw (they start on it by construction). Nothing else is re-checked: not a redrawn root, not
the redrawn node's subtree, not nodes moved by their parent. The release samples 100 x 100
points per pair; distances here are exact closed forms (Ericson, *Real-Time Collision Detection*
5.1.9), robust for parallel, collinear and zero-length segments.

Limbs whose centre lines touch or cross are accepted, as in the release (SPEC 2: about a fifth
of its 2d bodies have such a pair, since planar limbs cross where the one-sided rule does not
look: a limb's first ``min(1.4 r, L)`` and limbs moved by a redrawn parent). The earlier Decision
to refuse them is withdrawn; `first_crossing` still finds such a pair (distance below
``CROSS_TOL`` = 1e-6), to measure how many bodies have one.

Checking a finished body (`first_violation`, `is_valid`, `are_valid`) uses the order-free form of
the release's rule: a pair of limbs is a violation only if it fails in both directions (a child
against its parent: from the child's side only), so every body the release's incremental rule
accepts passes, whatever order its nodes are listed in.

Two implementations of the same arithmetic: numpy (`is_valid`, `segment_distance`, ...) and
plain floats (`seg_dist2`, `limb_geom`, `new_limb_ok`, `redrawn_limb_ok`, ...: faster for the few
pairs that sampling and mutation check at a time, with early exit). Both evaluate the identical
sequence of IEEE operations, so they agree bit for bit (tested).
"""

from __future__ import annotations

from math import sqrt

import numpy as np

from .predefined import structural_excludes
from .tree import Morphology

TRIM_FACTOR = 1.4  # the ignored prefix is min(TRIM_FACTOR * radius, length - TRIM_EPS)
TRIM_EPS = 1e-5
CROSS_TOL = 1e-6  # centre lines closer than this touch or cross (measured, not refused)
_TINY = 1e-200  # floor of the denominators: point-like or parallel pairs never divide by 0


# ---- numpy ----------------------------------------------------------------------------------------


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _clamp01(x: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(x, 0.0), 1.0)


def _params(a, e, b, c, f):
    """Parameters (s, t) in [0, 1] of the closest points p1 + s d1, p2 + t d2 of two segments.

    Inputs: a = d1.d1, e = d2.d2, b = d1.d2, c = d1.r, f = d2.r with r = p1 - p2.
    1. s = the minimiser over the two infinite lines, clamped to [0, 1];
    2. t = the closest parameter on segment 2 to the point s, clamped;
    3. s = the closest parameter on segment 1 to the point t, clamped.
    This is Ericson's algorithm: if step 2 does not clamp, (s, t) is already the global minimum
    and step 3 returns the same s (s is optimal for that t); if it clamps, step 3 is Ericson's
    recompute. For parallel segments (denominator 0) step 1 gives some s in [0, 1], and steps 2-3
    from *any* start give the exact minimum (an interval argument along the common direction).
    A zero-length segment has d = 0, so the terms with it vanish: point-segment distance.
    """
    den = a * e - b * b  # >= 0 up to rounding; 0 for parallel or point-like segments
    s = _clamp01((b * f - c * e) / np.maximum(den, _TINY))
    t = _clamp01((b * s + f) / np.maximum(e, _TINY))
    s = _clamp01((b * t - c) / np.maximum(a, _TINY))
    return s, t


def seg_dist2_np(p1, d1, p2, d2) -> np.ndarray:
    """Squared distance between segments p1 + [0,1] d1 and p2 + [0,1] d2; arrays (..., 3) broadcast."""
    r = p1 - p2
    s, t = _params(_dot(d1, d1), _dot(d2, d2), _dot(d1, d2), _dot(d1, r), _dot(d2, r))
    diff = r + s[..., None] * d1 - t[..., None] * d2
    return _dot(diff, diff)


def segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """Exact distance between segments [p1, q1] and [p2, q2]; arrays (..., 3) broadcast.

    Returns an array of the broadcast leading shape (a 0-d array for one pair).
    """
    p1, q1, p2, q2 = (np.asarray(v, dtype=np.float64) for v in (p1, q1, p2, q2))
    return np.sqrt(seg_dist2_np(p1, q1 - p1, p2, q2 - p2))


def closest_points(p1, q1, p2, q2) -> tuple[np.ndarray, np.ndarray]:
    """A closest pair of points (c1 on [p1, q1], c2 on [p2, q2]); arrays (..., 3) broadcast."""
    p1, q1, p2, q2 = (np.asarray(v, dtype=np.float64) for v in (p1, q1, p2, q2))
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    s, t = _params(_dot(d1, d1), _dot(d2, d2), _dot(d1, d2), _dot(d1, r), _dot(d2, r))
    return p1 + s[..., None] * d1, p2 + t[..., None] * d2


def body_arrays(body: Morphology) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(starts (n,3), extents (n,3), radii (n,), parents (n,)) of a body."""
    parents = np.array([n.parent for n in body.nodes], dtype=np.int64)
    ext = np.array([n.extent for n in body.nodes], dtype=np.float64).reshape(-1, 3)
    rad = np.array([n.radius for n in body.nodes], dtype=np.float64)
    att = [n.attachment for n in body.nodes]
    return compute_starts(parents, ext, att), ext, rad, parents


def compute_starts(parents, ext: np.ndarray, att) -> np.ndarray:
    """Limb starts: the root at the origin, a child at parent.start + attachment * parent.extent."""
    n = len(ext)
    starts = np.zeros((n, 3))
    for i in range(1, n):
        p = parents[i]
        starts[i] = starts[p] + att[i] * ext[p]
    return starts


def trim_fractions(ext: np.ndarray, rad: np.ndarray) -> np.ndarray:
    """Ignored fraction of each limb: min(1.4 r, L - 1e-5) / L, at least 0 (0 for a zero-length limb)."""
    length = np.sqrt(_dot(ext, ext))
    skip = np.minimum(TRIM_FACTOR * rad, length - TRIM_EPS)
    return np.maximum(skip / np.maximum(length, _TINY), 0.0)


def distance2_matrix(starts: np.ndarray, ext: np.ndarray, rad: np.ndarray) -> np.ndarray:
    """D2[i, k] = squared distance from limb i's checked (trimmed) part to limb k's centre line."""
    frac = trim_fractions(ext, rad)[..., None]
    ts = starts + frac * ext
    td = (1.0 - frac) * ext
    return seg_dist2_np(ts[..., :, None, :], td[..., :, None, :], starts[..., None, :, :], ext[..., None, :, :])


def centre_distance2_matrix(starts: np.ndarray, ext: np.ndarray) -> np.ndarray:
    """C2[i, k] = squared distance between the whole centre lines of limbs i and k."""
    return seg_dist2_np(starts[..., :, None, :], ext[..., :, None, :], starts[..., None, :, :], ext[..., None, :, :])


def collision_mask(parents) -> np.ndarray:
    """M[..., i, k]: limbs i and k collide in MuJoCo (i != k and neither is the other's parent)."""
    parents = np.asarray(parents)
    idx = np.arange(parents.shape[-1])
    child_of = parents[..., None, :] == idx[:, None]  # [i, k]: k is a child of i
    return (idx[:, None] != idx[None, :]) & ~child_of & ~np.swapaxes(child_of, -1, -2)


def violations(starts: np.ndarray, ext: np.ndarray, rad: np.ndarray, parents) -> np.ndarray:
    """Boolean (..., n, n), symmetric: the pair (i, k) breaks the order-free release rule
    (module docstring)."""
    parents = np.asarray(parents)
    hits = distance2_matrix(starts, ext, rad) < (rad * rad)[..., :, None]
    idx = np.arange(parents.shape[-1])
    child_of = parents[..., None, :] == idx[:, None]  # [i, k]: k is a child of i
    collide = collision_mask(parents)
    both = hits & np.swapaxes(hits, -1, -2) & collide
    child_side = np.swapaxes(hits, -1, -2) & child_of  # [i, k]: child k's part hits parent i
    return both | child_side | np.swapaxes(child_side, -1, -2)


def first_crossing(body: Morphology, exempt: tuple[tuple[int, int], ...] | None = None) -> str | None:
    """None, or a one-line message naming the first pair of limbs whose centre lines touch.

    exempt: node pairs that do not collide (default: `predefined.structural_excludes` of the
    body's scenario: the cheetah's head and front thigh)."""
    exempt = _exempt(body) if exempt is None else exempt
    starts, ext, _, parents = body_arrays(body)
    c2 = centre_distance2_matrix(starts, ext)
    bad = collision_mask(parents) & (c2 < CROSS_TOL * CROSS_TOL)
    for i, k in exempt:
        if max(i, k) < len(ext):
            bad[i, k] = bad[k, i] = False
    if not bad.any():
        return None
    i, k = (int(v) for v in np.argwhere(bad)[0])
    return (
        f"node {i}: its centre line touches node {k}'s (distance {sqrt(float(c2[i, k])):.2e} < {CROSS_TOL:g}); "
        "the release accepts such bodies (SPEC section 2)"
    )


def _exempt(body: Morphology) -> tuple[tuple[int, int], ...]:
    return structural_excludes(body.scenario)


def _clear(bad: np.ndarray, exempt) -> np.ndarray:
    for i, k in exempt:
        if max(i, k) < bad.shape[-1]:
            bad[..., i, k] = bad[..., k, i] = False
    return bad


def first_violation(body: Morphology) -> str | None:
    """None if the body is valid (the order-free release rule), else a one-line message naming
    the first offending limb."""
    starts, ext, rad, parents = body_arrays(body)
    bad = _clear(violations(starts, ext, rad, parents), _exempt(body))
    if not bad.any():
        return None
    i, k = (int(v) for v in np.argwhere(bad)[0])
    a, b = (k, i) if body.nodes[k].parent == i else (i, k)  # a child is checked from its side
    d2 = distance2_matrix(starts, ext, rad)
    return (
        f"node {a}: limb comes within {sqrt(float(d2[a, b])):.4f} of node {b}'s centre line, closer than its "
        f"radius {rad[a]:.4f} (self-intersection; its first min({TRIM_FACTOR} * radius, length - {TRIM_EPS:g}) is ignored)"
    )


def is_valid(body: Morphology) -> bool:
    """True if the body does not break the order-free release rule."""
    return not _clear(violations(*body_arrays(body)), _exempt(body)).any()


def are_valid(bodies, chunk: int = 1024) -> np.ndarray:
    """(len(bodies),) bool: `is_valid` of many bodies at once (vectorised over bodies).

    Bodies are padded to the largest size of each chunk; padded limbs take part in no pair.
    """
    bodies = list(bodies)
    out = np.zeros(len(bodies), dtype=bool)
    for lo in range(0, len(bodies), chunk):
        part = bodies[lo : lo + chunk]
        nb = len(part)
        size = max(b.num_nodes for b in part)
        ext = np.zeros((nb, size, 3))
        rad = np.ones((nb, size))
        att = np.zeros((nb, size))
        parents = np.full((nb, size), -2, dtype=np.int64)  # -2: padding
        for b, body in enumerate(part):
            n = body.num_nodes
            ext[b, :n] = [node.extent for node in body.nodes]
            rad[b, :n] = [node.radius for node in body.nodes]
            att[b, :n] = [node.attachment for node in body.nodes]
            parents[b, :n] = [node.parent for node in body.nodes]
        rows = np.arange(nb)
        starts = np.zeros((nb, size, 3))
        for i in range(1, size):
            p = np.maximum(parents[:, i], 0)
            starts[:, i] = starts[rows, p] + att[:, i, None] * ext[rows, p]
        real = parents > -2
        bad = violations(starts, ext, rad, parents) & real[:, :, None] & real[:, None, :]
        for b, body in enumerate(part):
            _clear(bad[b], _exempt(body))
        out[lo : lo + nb] = ~bad.any(axis=(1, 2))
    return out


def limb_is_valid(body: Morphology, i: int) -> bool:
    """The check made when node i is placed or redrawn: the release's rule for limb i against
    every limb but its own children (always true for i = 0: the release checks no redrawn
    root, and for a fixed structure: nothing is placed)."""
    starts, ext, rad, parents = body_arrays(body)
    n = len(ext)
    if not 0 <= i < n:
        raise IndexError(f"node {i}: no such node (body has {n})")
    if i == 0 or _exempt(body):
        return True
    d2 = distance2_matrix(starts, ext, rad)[i]
    others = (np.arange(n) != i) & (parents != i)
    return not (others & (d2 < rad[i] * rad[i])).any()


# ---- plain floats (same arithmetic) ---------------------------------------------------------------


def seg_dist2(px, py, pz, ux, uy, uz, qx, qy, qz, vx, vy, vz) -> float:
    """Squared distance between segments p + [0,1] u and q + [0,1] v (floats; = `seg_dist2_np`)."""
    rx = px - qx
    ry = py - qy
    rz = pz - qz
    a = ux * ux + uy * uy + uz * uz
    e = vx * vx + vy * vy + vz * vz
    b = ux * vx + uy * vy + uz * vz
    c = ux * rx + uy * ry + uz * rz
    f = vx * rx + vy * ry + vz * rz
    den = a * e - b * b
    s = (b * f - c * e) / (den if den > _TINY else _TINY)
    s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    t = (b * s + f) / (e if e > _TINY else _TINY)
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    s = (b * t - c) / (a if a > _TINY else _TINY)
    s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    dx = rx + s * ux - t * vx
    dy = ry + s * uy - t * vy
    dz = rz + s * uz - t * vz
    return dx * dx + dy * dy + dz * dz


def limb_geom(sx: float, sy: float, sz: float, ex: float, ey: float, ez: float, r: float) -> tuple:
    """(start 3, extent 3, checked start 3, checked extent 3, r^2) of one limb, as floats."""
    length = sqrt(ex * ex + ey * ey + ez * ez)
    skip = TRIM_FACTOR * r
    if length - TRIM_EPS < skip:
        skip = length - TRIM_EPS
    frac = skip / (length if length > _TINY else _TINY)
    if frac < 0.0:
        frac = 0.0
    keep = 1.0 - frac
    return (
        sx,
        sy,
        sz,
        ex,
        ey,
        ez,
        sx + frac * ex,
        sy + frac * ey,
        sz + frac * ez,
        keep * ex,
        keep * ey,
        keep * ez,
        r * r,
    )


def body_geoms(parents, ext, att, rad) -> list[tuple]:
    """`limb_geom` of every limb of a body given as lists (ext: (x, y, z) per limb)."""
    geoms: list[tuple] = []
    for i, (ex, ey, ez) in enumerate(ext):
        p = parents[i]
        if p < 0:
            sx = sy = sz = 0.0
        else:
            g = geoms[p]
            a = att[i]
            sx = g[0] + a * g[3]
            sy = g[1] + a * g[4]
            sz = g[2] + a * g[5]
        geoms.append(limb_geom(sx, sy, sz, ex, ey, ez, rad[i]))
    return geoms


def hits(g: tuple, h: tuple) -> bool:
    """The release's test: does g's checked part come closer than g's radius to h's centre line?"""
    return seg_dist2(g[6], g[7], g[8], g[9], g[10], g[11], h[0], h[1], h[2], h[3], h[4], h[5]) < g[12]


def new_limb_ok(geoms: list[tuple], parent: int, new: tuple) -> bool:
    """Sampling and growth: may `new` (a `limb_geom`) be placed as a child of `parent`? The
    release's rule against every limb placed so far (the parent first: the likeliest hit)."""
    if hits(new, geoms[parent]):
        return False
    for k, g in enumerate(geoms):
        if k != parent and hits(new, g):
            return False
    return True


def redrawn_limb_ok(geoms: list[tuple], parents, i: int, exempt: tuple[tuple[int, int], ...] = ()) -> bool:
    """Mutation: after node i's parameters were redrawn (`geoms` = the whole body with them,
    its subtree moved along), the release's rule for limb i against every limb but its own
    children. A root is not checked (the release checks no redrawn root), nor a fixed
    structure (the cheetah: `exempt` non-empty; only its parameters evolve)."""
    if i > 0 and not exempt:
        g = geoms[i]
        for k, h in enumerate(geoms):
            if k != i and parents[k] != i and hits(g, h):
                return False
    return True


def placed_in_order_ok(geoms: list[tuple], parents) -> bool:
    """A whole body as the release's sampler would accept it built in listing order: each limb
    against every earlier one (the release's rule)."""
    for i in range(1, len(geoms)):
        if not new_limb_ok(geoms[:i], parents[i], geoms[i]):
            return False
    return True
