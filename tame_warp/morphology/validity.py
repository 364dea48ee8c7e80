"""Self-intersection check of a body (SPEC section 2), with exact segment-segment distances.

Rule: limb ``i`` is invalid if its segment, *without* its first ``min(1.4 * r_i, length_i)``
(the part next to its attachment point), comes closer than ``r_i`` (its own radius) to the
segment of any other limb ``k`` of the tree. Every ordered pair ``(i, k)`` is checked except
``k`` a child of ``i``: a child starts on its parent's segment by construction, so that pair is
checked from the child's side only (the child's trimmed segment against the parent's full one).
Parent, siblings, grandparents and unrelated limbs are all checked, both ways.

What is left of a limb no longer than ``1.4 * r`` is the single point at its end (still
checked). Distances are exact closed forms (Ericson, *Real-Time Collision Detection* 5.1.9),
robust for parallel, collinear and zero-length segments.

Two implementations of the same arithmetic: numpy (`is_valid`, `segment_distance`, ...) and
plain floats (`seg_dist2`, `limbs_valid`, `leaf_ok`: faster for the few pairs that sampling and
mutation check at a time, with early exit). Both evaluate the identical sequence of IEEE
operations, so they agree bit for bit (tested).
"""

from __future__ import annotations

from math import sqrt

import numpy as np

from .tree import Morphology

TRIM_FACTOR = 1.4  # the ignored prefix is min(TRIM_FACTOR * radius, length)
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
    """Ignored fraction of each limb: min(1.4 r / length, 1) (1 for a zero-length limb)."""
    return np.minimum(TRIM_FACTOR * rad / np.maximum(np.sqrt(_dot(ext, ext)), _TINY), 1.0)


def distance2_matrix(starts: np.ndarray, ext: np.ndarray, rad: np.ndarray) -> np.ndarray:
    """D2[i, k] = squared distance from limb i's trimmed segment to limb k's full segment."""
    frac = trim_fractions(ext, rad)[:, None]
    ts = starts + frac * ext
    td = (1.0 - frac) * ext
    return seg_dist2_np(ts[:, None, :], td[:, None, :], starts[None, :, :], ext[None, :, :])


def pair_mask(parents) -> np.ndarray:
    """M[i, k] = the ordered pair (i, k) is checked: k != i and k is not a child of i."""
    parents = np.asarray(parents)
    idx = np.arange(len(parents))
    return (idx[:, None] != idx[None, :]) & (parents[None, :] != idx[:, None])


def violations(starts: np.ndarray, ext: np.ndarray, rad: np.ndarray, parents) -> np.ndarray:
    """Boolean (n, n): limb i comes closer than its radius to limb k (checked pairs only)."""
    return pair_mask(parents) & (distance2_matrix(starts, ext, rad) < (rad * rad)[:, None])


def first_violation(body: Morphology) -> str | None:
    """None if the body is valid, else a one-line message naming the first offending limb."""
    starts, ext, rad, parents = body_arrays(body)
    bad = violations(starts, ext, rad, parents)
    if not bad.any():
        return None
    i, k = (int(v) for v in np.argwhere(bad)[0])
    d = sqrt(float(distance2_matrix(starts, ext, rad)[i, k]))
    return (
        f"node {i}: limb comes within {d:.4f} of node {k}'s segment, closer than its radius "
        f"{rad[i]:.4f} (self-intersection; its first min({TRIM_FACTOR} * radius, length) is ignored)"
    )


def is_valid(body: Morphology) -> bool:
    """True if no limb comes closer than its radius to another limb (the rule above)."""
    return not violations(*body_arrays(body)).any()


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
        frac = trim_fractions(ext, rad)[..., None]
        ts = starts + frac * ext
        td = (1.0 - frac) * ext
        d2 = seg_dist2_np(ts[:, :, None, :], td[:, :, None, :], starts[:, None, :, :], ext[:, None, :, :])
        real = parents > -2
        idx = np.arange(size)
        mask = (
            real[:, :, None]
            & real[:, None, :]
            & (idx[:, None] != idx[None, :])[None]
            & (parents[:, None, :] != idx[None, :, None])
        )
        out[lo : lo + nb] = ~np.any(mask & (d2 < (rad * rad)[:, :, None]), axis=(1, 2))
    return out


def limb_is_valid(body: Morphology, i: int) -> bool:
    """Check only the pairs involving limb i (both directions) against the rest of the tree.

    Exact for a new or changed *leaf*. If limb i has descendants, changing it moves them too, so
    the whole body must be checked with `is_valid`.
    """
    starts, ext, rad, parents = body_arrays(body)
    n = len(ext)
    if not 0 <= i < n:
        raise IndexError(f"node {i}: no such node (body has {n})")
    bad = violations(starts, ext, rad, parents)
    return not (bad[i].any() or bad[:, i].any())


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
    """(start 3, extent 3, trimmed start 3, trimmed extent 3, r^2) of one limb, as floats."""
    length = sqrt(ex * ex + ey * ey + ez * ez)
    frac = TRIM_FACTOR * r / (length if length > _TINY else _TINY)
    if frac > 1.0:
        frac = 1.0
    keep = 1.0 - frac
    return (sx, sy, sz, ex, ey, ez, sx + frac * ex, sy + frac * ey, sz + frac * ez,
            keep * ex, keep * ey, keep * ez, r * r)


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


def _hits(g: tuple, h: tuple) -> bool:
    """Does g's trimmed segment come closer than g's radius to h's full segment?"""
    return seg_dist2(g[6], g[7], g[8], g[9], g[10], g[11], h[0], h[1], h[2], h[3], h[4], h[5]) < g[12]


def limbs_valid(geoms: list[tuple], parents) -> bool:
    """The whole-body rule on `body_geoms` output (early exit at the first violation)."""
    n = len(geoms)
    for i in range(n):
        g = geoms[i]
        for k in range(n):
            if k != i and parents[k] != i and _hits(g, geoms[k]):
                return False
    return True


def leaf_ok(geoms: list[tuple], parent: int, new: tuple) -> bool:
    """Would `new` (a `limb_geom`), a new leaf child of `parent`, keep the body valid?

    Its trimmed segment against every existing limb (the parent first: the likeliest hit), and
    every existing limb's trimmed segment against it, except the parent's.
    """
    if _hits(new, geoms[parent]):
        return False
    for k, g in enumerate(geoms):
        if k != parent and (_hits(new, g) or _hits(g, new)):
            return False
    return True
