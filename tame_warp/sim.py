"""`WarpSim`: one mujoco_warp model and its batched data on one Warp device.

The one owner of mujoco_warp state for both users of it: the mjwarp rollout backend
(`tame_warp.rollout`, nworld = episodes of a population model) and the evaluation env
(`tame_warp.evaluate.env.BodyVecEnv`, nworld = copies of one body). It uploads the model
(`tame_warp.mjwarp_upload`: in time linear in the geom pairs that can collide), sizes the
per-world contact and constraint buffers, warms up and captures a step function into a Warp
graph (a CUDA graph on GPU, Warp's CPU graph on CPU), reads mujoco_warp's overflow flags and
doubles the buffers on a hard overflow. What a step does (controls, task kernels) stays with
the caller.

Warp and mujoco_warp are imported when a simulation is made, not with this module: the native
backend uses `UNSTABLE_THRESHOLD`, `BufferSizes` and `PhysicsOverflowError` without starting Warp.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import mjwarp_upload

if TYPE_CHECKING:
    import mujoco

    from .scene import PopulationModel

UNSTABLE_THRESHOLD = 1e4  # |qpos| or |qvel| beyond this (m, rad, m/s) is an exploded body


class PhysicsOverflowError(RuntimeError):
    """Contact/constraint buffers overflowed and could not be grown enough."""


def init_warp():
    """Import and initialise Warp without its per-module load/compile lines (warnings stay)."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    return wp


def warp_device_name(device: str | None = None) -> str:
    """The Warp device a step runs on: `device`, or cuda:0 where there is one, else cpu."""
    wp = init_warp()
    return str(wp.get_device(device or ("cuda:0" if wp.is_cuda_available() else "cpu")))


def round_up(n: int, q: int = 32) -> int:
    return int((n + q - 1) // q * q)


@dataclass
class BufferSizes:
    """mujoco_warp per-world contact and constraint capacities (grown on overflow)."""

    nconmax: int
    njmax: int

    @classmethod
    def for_model(cls, pm: PopulationModel) -> BufferSizes:
        # Each active limb touches the ground at both ends and may touch two other limbs:
        # ~4 contacts per limb, condim 3 -> 3 rows (pyramidal: 4) each, plus joint limits.
        # MuJoCo C measured ~0.55 contacts per limb per world on 2d terrain (97 for 24 bodies);
        # 2 per limb leaves headroom. Pyramidal condim-3 contacts take 4 rows each, plus one
        # row per joint limit. mujoco_warp's solver cost grows with these capacities, so they
        # start near real use and grow on overflow instead of starting at its large defaults.
        nlimb = int(pm.node_active.sum()) + pm.box_body.size
        ncon = max(32, 2 * nlimb + 8 * pm.box_body.size)
        njmax = max(64, 4 * ncon + int(pm.joint_active.sum()))
        return cls(round_up(ncon), round_up(njmax))

    def doubled(self) -> BufferSizes:
        return BufferSizes(self.nconmax * 2, self.njmax * 2)


def hard_overflow_bits() -> int:
    """Overflow bits that make results wrong (the solver's iteration limits only cost accuracy)."""
    import mujoco_warp as mjw

    kind = mjw.OverflowType
    bits = kind.NEFC | kind.NJMAX_NNZ | kind.BROADPHASE | kind.NARROWPHASE | kind.CCD | kind.HFIELD | kind.EPA_HORIZON
    return int(bits)


@dataclass(frozen=True)
class Overflow:
    """mujoco_warp's overflow flags of one read, summed over the worlds."""

    hard_bits: int  # OR of every world's hard bits: 0 = results are right
    solver_limited: int  # worlds where only the solver's iteration limit was hit (not an error)

    @property
    def hard(self) -> bool:
        return self.hard_bits != 0


def graph_chunk(steps: int, most: int = 5) -> int:
    """Steps per captured graph: the largest divisor of `steps` up to `most`. A generation captures
    anew (a new model), and capturing costs Python time per recorded kernel: a whole 350-step
    episode cost ~6 s on an H200, 25 steps 1/14 of that, 5 steps a fifth of 25's (0.77 -> 0.13 s
    on the Warp CPU device, this EPYC) while the replays step as fast (0.32 s either way)."""
    return max(d for d in range(1, min(steps, most) + 1) if steps % d == 0)


def capture(fn: Callable[[], None], device):
    """Record fn into a Warp graph on `device`; None where the device cannot capture."""
    import warp as wp

    try:
        with wp.ScopedCapture(device=device, force_module_load=False) as cap:
            fn()
        return cap.graph
    except Exception as exc:  # still correct, just slower: say so instead of hiding it
        warnings.warn(
            f"mjwarp: graph capture on {device} failed ({type(exc).__name__}: {exc}); stepping without a graph",
            stacklevel=2,
        )
        return None


# Data fields that carry a world's state across a buffer growth (the rest is recomputed)
STATE_FIELDS = ("qpos", "qvel", "act", "ctrl", "time")


class WarpSim:
    """mujoco_warp ``Model`` (`model`) and ``Data`` of `nworld` worlds (`data`) on `device`.

    buffers: per-world contact/constraint capacities (None: mujoco_warp's own defaults, for
    benchmarks). `data` is replaced by `grow`: read it through the attribute at call time, and
    capture again after a growth (the old graph refers to the old arrays).
    """

    def __init__(self, mj_model: mujoco.MjModel, nworld: int, buffers: BufferSizes | None, device):
        import mujoco_warp as mjw

        from .mjwarp_fixes import align_with_mujoco_c

        self.wp, self.mjw = init_warp(), mjw
        align_with_mujoco_c()
        self.mj_model, self.nworld, self.buffers = mj_model, int(nworld), buffers
        self.device = self.wp.get_device(device)
        self.growths = 0
        self.graph = None
        self.last_overflow = Overflow(0, 0)
        self.timings: dict[str, float] = {}  # seconds of the host phases: upload (model), data
        with self.scope():
            t0 = time.perf_counter()
            # upstream's put_model/make_data walk every geom pair: quadratic in the geom count
            self.pairs = mjwarp_upload.candidate_pairs(mj_model)
            self.model = mjwarp_upload.put_model(mj_model, self.pairs)
            self.model.opt.warn_overflow = 0  # `overflow` reads Data.overflow; no prints from kernels
            t1 = time.perf_counter()
            self.data = self._make_data()
            self.timings = {"upload": t1 - t0, "data": time.perf_counter() - t1}

    def _make_data(self):
        b = self.buffers
        if b is None:
            return mjwarp_upload.make_data(self.mj_model, self.nworld, pairs=self.pairs)
        return mjwarp_upload.make_data(self.mj_model, self.nworld, b.nconmax, b.njmax, pairs=self.pairs)

    def scope(self):
        """Context in which Warp allocates and launches on this simulation's device."""
        return self.wp.ScopedDevice(self.device)

    # ---- physics
    def step(self) -> None:
        self.mjw.step(self.model, self.data)

    def reset(self) -> None:
        """Every world back to the model's initial state (mujoco_warp ``reset_data``)."""
        self.mjw.reset_data(self.model, self.data)

    def kinematics(self, velocities: bool = False) -> None:
        """Forward kinematics of the current state (``xpos``, ``xmat``, ...); with `velocities`
        also the COM frames and subtree velocities (``subtree_linvel``)."""
        mjw, m, d = self.mjw, self.model, self.data
        mjw.kinematics(m, d)
        if velocities:
            mjw.com_pos(m, d)
            mjw.com_vel(m, d)
            mjw.subtree_vel(m, d)

    # ---- graphs
    def capture(self, fn: Callable[[], None], warm_up: Callable[[], None] | None = None) -> bool:
        """Record fn into the graph that `launch` replays; False (warned) where the device cannot.

        warm_up runs first, uncaptured: it must launch every kernel fn launches, because a
        capture cannot compile or load a Warp module."""
        with self.scope():
            if warm_up is not None:
                warm_up()
            self.graph = capture(fn, self.device)
        return self.graph is not None

    def launch(self, fn: Callable[[], None]) -> None:
        """Replay the captured graph, or call fn (the captured function) where none is held."""
        with self.scope():
            if self.graph is not None:
                self.wp.capture_launch(self.graph)
            else:
                fn()

    # ---- buffers
    def overflow(self) -> Overflow:
        """Read mujoco_warp's per-world overflow flags (one host sync)."""
        flags = self.data.overflow.numpy()
        self.last_overflow = Overflow(
            hard_bits=int(np.bitwise_or.reduce(flags & hard_overflow_bits())),
            solver_limited=int(np.count_nonzero(flags & ~hard_overflow_bits())),
        )
        return self.last_overflow

    def grow(self, max_growths: int, who: str, keep_state: bool = False) -> None:
        """Double the contact/constraint buffers (new `data`, no graph). keep_state copies every
        world's STATE_FIELDS into the new data (its kinematics is then stale: recompute it).
        Raises PhysicsOverflowError instead when `max_growths` doublings were done already."""
        b = self.buffers
        if b is None or self.growths >= max_growths:
            at = "mujoco_warp's default sizes" if b is None else f"nconmax={b.nconmax}, njmax={b.njmax} per world"
            raise PhysicsOverflowError(
                f"{who}: contact/constraint buffers overflow at {at} after {self.growths} "
                f"doublings (overflow bits {self.last_overflow.hard_bits})"
            )
        old = self.data
        self.buffers = b.doubled()
        self.graph = None
        with self.scope():
            self.data = self._make_data()
            if keep_state:
                for name in STATE_FIELDS:
                    self.wp.copy(getattr(self.data, name), getattr(old, name))
        self.growths += 1


__all__ = [
    "BufferSizes",
    "Overflow",
    "PhysicsOverflowError",
    "STATE_FIELDS",
    "UNSTABLE_THRESHOLD",
    "WarpSim",
    "capture",
    "graph_chunk",
    "hard_overflow_bits",
    "init_warp",
    "round_up",
]
