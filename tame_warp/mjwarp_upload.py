"""Uploading a model to mujoco_warp in time linear in the geom pairs that can collide.

mujoco_warp 4.0.0's `put_model` lists all ngeom (ngeom - 1) / 2 geom pairs (`np.triu_indices`),
builds a dozen arrays of that length, filters them, counts pair types in a Python loop over every
pair and uploads two full-triangle arrays. A 3d population on the release's box columns has
~21,600 geoms (233M pairs) of which ~200k can collide: a body's geoms with each other and with its
own terrain, one contype/conaffinity bit per slot. `make_data`, for a sparse model (nv > 32), walks
the same pairs once more in a pure-Python double loop to estimate the contact Jacobian's
non-zeros. Together they cost a 3d generation ~25 s on a GPU machine, and they are why a 3d model
held 4 bodies (docs/benchmarks.md).

Every filter put_model applies works pair by pair: contype/conaffinity share a bit, not the same
weld body, not two dof-less welds, not parent and child, not excluded. So fed the sorted pairs
that share a bit and have a dof on at least one side (`candidate_pairs`, found bit by bit: linear
in that count) instead of all pairs, the same code gives the same filtered pair list, the same
pair-type counts and the same broadphase choice. `put_model` here runs upstream's put_model with
that one list swapped in while it runs; `make_data` runs upstream's make_data with its non-zero
estimate taken over the body pairs of the candidates (the pairs it skips have no dofs on either
side, so they add nothing to the maximum it takes). Both answer upstream's package-version
checks once per process (each parses the installed package's metadata: a quarter of a 2d upload).

What differs from upstream's Model: `nxn_geom_pair` and `nxn_pairid`, which upstream fills over
the full triangle, hold the candidate pairs. Only two readers index them by a full-triangle
position: the SAP broadphase (upstream picks it only at >= 250,000 kept pairs; then this module
uploads with upstream's put_model instead) and collision sensors (none in our models; a model
with any also goes to upstream). The NXN broadphase, the one used, reads the filtered arrays,
which are equal. Models with explicit <pair>s or flexes go to upstream too: its code indexes
them by full-triangle position as well.

The swap relies on upstream's source as of 4.0.0: on another version (the functions' source
differs from the hashes below) both functions are upstream's, with one warning.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import threading
import warnings

import mujoco
import numpy as np

# sha256 of the upstream source this relies on (mujoco_warp 4.0.0): the two functions whose
# pair walks are replaced, the one that calls the second, the broadphase dispatch and NXN
# broadphase (the step's only readers of the pair lists under NXN), and the version check that
# is answered once per spec
UPSTREAM_SOURCE = {
    "io.put_model": "4e25df8f6c58e5c065524a0f1a7be1fef44ecc731a1771ac3e8592f4e9dbd0d1",
    "io._calculate_max_contact_nnz": "19b88689c824340549d566ca05350ea88f2d8145ebce070a8e695569c1806af1",
    "io._default_njmax_nnz": "c33e7bbf90b1abad7a8930ea96b227de6af8225e03ee467d5494dfee44567f21",
    "collision_driver.collision": "f38e5210870700e0892223a512af43ec8e5969a3c643d659df0efd59d0f9fe5b",
    "collision_driver.nxn_broadphase": "e0bc5054607af27ee64b0691c7b6918928dd9b7729534362e6f0103b7bdbf92e",
    "util_pkg.check_version": "ee6e683c6a93a2888ee1db74b29e805898aeda16ab41d2cbff6cc92990d41f56",
}
NXN_PAIR_LIMIT = 250_000  # upstream's put_model picks the NXN broadphase below this many kept pairs

Pairs = tuple[np.ndarray, np.ndarray]  # (geom1, geom2) index arrays, geom1 < geom2

_lock = threading.Lock()  # `swapped` changes module globals of mujoco_warp's io for one call
_checked: bool | None = None


def source_digest(fn) -> str:
    return hashlib.sha256(inspect.getsource(fn).encode()).hexdigest()


def upstream_function(name: str):
    """'module.function' of mujoco_warp._src."""
    import importlib

    module, fn = name.split(".")
    return getattr(importlib.import_module(f"mujoco_warp._src.{module}"), fn)


def upstream_matches() -> bool:
    """True where mujoco_warp's io functions are the ones this module was written against;
    otherwise warns once and every upload here is upstream's own."""
    global _checked
    if _checked is None:
        differs = [name for name, digest in UPSTREAM_SOURCE.items() if source_digest(upstream_function(name)) != digest]
        _checked = not differs
        if differs:
            warnings.warn(
                "tame_warp.mjwarp_upload: mujoco_warp's " + ", ".join(differs) + " differ from 4.0.0's; "
                "models are uploaded with plain put_model/make_data (quadratic in the geom count)",
                stacklevel=2,
            )
    return _checked


def dof_geoms(mjm: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) bool: the geom's weld body has dofs (put_model drops pairs of two that have none)."""
    return mjm.body_dofnum[mjm.body_weldid[mjm.geom_bodyid]] > 0


def candidate_pairs(mjm: mujoco.MjModel) -> Pairs:
    """(geom1, geom2), geom1 < geom2, in upstream's order (row-major upper triangle): every pair
    whose contype and conaffinity share a bit one way or the other and of which at least one geom
    has dofs. A superset of the pairs put_model keeps, found bit by bit."""
    n = mjm.ngeom
    contype = mjm.geom_contype.astype(np.int64) & 0xFFFFFFFF
    conaff = mjm.geom_conaffinity.astype(np.int64) & 0xFFFFFFFF
    moving = dof_geoms(mjm)
    keys = []
    for bit in range(32):
        a = np.flatnonzero((contype >> bit) & 1)
        c = np.flatnonzero((conaff >> bit) & 1)
        if a.size == 0 or c.size == 0:
            continue
        # (moving a) x (any c), then (static a) x (moving c): each pair of this bit once
        for x, y in ((a[moving[a]], c), (a[~moving[a]], c[moving[c]])):
            if x.size and y.size:
                i, j = np.repeat(x, y.size), np.tile(y, x.size)
                lo, hi = np.minimum(i, j), np.maximum(i, j)
                keep = lo != hi
                keys.append(lo[keep] * n + hi[keep])
    if not keys:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    key = np.sort(np.concatenate(keys))
    key = key[np.r_[True, key[1:] != key[:-1]]]  # a pair with several common bits, once
    return key // n, key % n


def handled(mjm: mujoco.MjModel) -> bool:
    """Models whose upload this module can shorten (see the module docstring for the rest)."""
    collision_sensors = np.isin(
        mjm.sensor_type,
        (mujoco.mjtSensor.mjSENS_GEOMDIST, mujoco.mjtSensor.mjSENS_GEOMNORMAL, mujoco.mjtSensor.mjSENS_GEOMFROMTO),
    )
    return mjm.npair == 0 and mjm.nflex == 0 and not collision_sensors.any() and upstream_matches()


class _NumpyWithPairList:
    """numpy, except that `triu_indices(ngeom, k=1)` answers the candidate pairs."""

    def __init__(self, ngeom: int, pairs: Pairs):
        self.ngeom_, self.pairs_ = ngeom, pairs

    def __getattr__(self, name):
        return getattr(np, name)

    def triu_indices(self, n, k=0, m=None):
        if n == self.ngeom_ and k == 1 and m is None:
            return self.pairs_
        return np.triu_indices(n, k, m)


@functools.cache
def installed_version_satisfies(spec: str) -> bool:
    """mujoco_warp's `util_pkg.check_version`, once per spec: it parses the package's metadata on
    every call (a quarter of a 2d population's upload), and the installed packages do not
    change while a process runs."""
    from mujoco_warp._src import util_pkg

    return util_pkg.check_version(spec)


class _MemoVersions:
    """mujoco_warp's util_pkg with `check_version` answered by `installed_version_satisfies`."""

    def __getattr__(self, name):
        from mujoco_warp._src import util_pkg

        return getattr(util_pkg, name)

    def check_version(self, spec: str) -> bool:
        return installed_version_satisfies(spec)


@contextlib.contextmanager
def swapped(module, **names):
    """Module globals of mujoco_warp replaced for one call (under a lock: they are process-wide)."""
    with _lock:
        old = {name: getattr(module, name) for name in names}
        for name, value in names.items():
            setattr(module, name, value)
        try:
            yield
        finally:
            for name, value in old.items():
                setattr(module, name, value)


def put_model(mjm: mujoco.MjModel, pairs: Pairs | None = None):
    """`mujoco_warp.put_model(mjm)` in time linear in the candidate pairs (module docstring);
    `pairs`: `candidate_pairs(mjm)` where the caller has them already."""
    import mujoco_warp as mjw
    from mujoco_warp._src import io

    if not handled(mjm):
        return mjw.put_model(mjm)
    pairs = candidate_pairs(mjm) if pairs is None else pairs
    with swapped(io, np=_NumpyWithPairList(mjm.ngeom, pairs), util_pkg=_MemoVersions()):
        model = mjw.put_model(mjm)
    if model.nxn_geom_pair_filtered.shape[0] >= NXN_PAIR_LIMIT:
        # upstream chose a SAP broadphase, which reads the full triangle: upload that instead
        return mjw.put_model(mjm)
    return model


def max_contact_nnz(mjm: mujoco.MjModel, pairs: Pairs | None = None) -> int:
    """The most dofs one contact can involve: over the body pairs of the candidate geom pairs,
    the size of the union of the two bodies' dof chains (their weld bodies' dofs and all ancestor
    dofs). Pairs outside the candidates have no dofs on either side: they add nothing."""
    g1, g2 = candidate_pairs(mjm) if pairs is None else pairs
    b1, b2 = mjm.geom_bodyid[g1], mjm.geom_bodyid[g2]
    apart = b1 != b2
    if not apart.any():
        return 0
    key = np.unique(np.minimum(b1[apart], b2[apart]) * mjm.nbody + np.maximum(b1[apart], b2[apart]))
    chains = dof_chains(mjm)
    return int((chains[key // mjm.nbody] | chains[key % mjm.nbody]).sum(axis=1).max())


def dof_chains(mjm: mujoco.MjModel) -> np.ndarray:
    """(nbody, nv) bool: the dofs that move body b (its weld body's dofs and their ancestors)."""
    chains = np.zeros((mjm.nbody, mjm.nv), dtype=bool)
    for b in range(mjm.nbody):
        w = mjm.body_weldid[b]
        dof = mjm.body_dofadr[w] + mjm.body_dofnum[w] - 1
        while dof >= 0:
            chains[b, dof] = True
            dof = mjm.dof_parentid[dof]
    return chains


def make_data(
    mjm: mujoco.MjModel, nworld: int, nconmax: int | None = None, njmax: int | None = None, pairs: Pairs | None = None
):
    """`mujoco_warp.make_data` with its contact non-zero estimate from `max_contact_nnz`."""
    import mujoco_warp as mjw
    from mujoco_warp._src import io

    kw = {} if nconmax is None else dict(nconmax=nconmax, njmax=njmax)
    if not handled(mjm):
        return mjw.make_data(mjm, nworld=nworld, **kw)
    most = max_contact_nnz(mjm, pairs)
    with swapped(io, _calculate_max_contact_nnz=lambda _m: most, util_pkg=_MemoVersions()):
        return mjw.make_data(mjm, nworld=nworld, **kw)


__all__ = [
    "NXN_PAIR_LIMIT",
    "Pairs",
    "UPSTREAM_SOURCE",
    "candidate_pairs",
    "dof_chains",
    "dof_geoms",
    "handled",
    "installed_version_satisfies",
    "make_data",
    "max_contact_nnz",
    "put_model",
    "source_digest",
    "swapped",
    "upstream_function",
    "upstream_matches",
]
