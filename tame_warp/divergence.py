"""How far two sets of final states of the same episodes are apart, in the terms that matter to TAME.

Used to compare the backends (mjwarp vs native), the terrain forms (height field vs the
release's box columns) and the physics' own chaos (the same bodies started 1e-7 apart); see
docs/rollouts.md. All inputs are one body's final states, (episodes, K, 3), of the same labels.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .morphology import Morphology
from .rollout import Rollouts, collect
from .scenarios import Scenario

CHAOS_START = 1e-7  # chaos: hinge qpos and qvel of the start pose perturbed by N(0, (1e-7)^2)
MOTION_FLOOR = 1e-3  # m: a body (or box) that moves less than this is compared on this scale


def motion_scale(states: np.ndarray) -> float:
    """Mean |deviation| of the coordinates from their mean over episodes (how far episodes spread)."""
    return float(np.mean(np.abs(states - states.mean(0))))


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """Mean |a - b| over coordinates, relative to `motion_scale(a)`, at least MOTION_FLOOR (push:
    boxes the arm never reaches only settle by micrometres, which is no scale to divide by)."""
    return float(np.mean(np.abs(a - b)) / max(motion_scale(a), MOTION_FLOOR))


def close_pairs(states: np.ndarray, noise: float) -> np.ndarray:
    """(E, E) bool: episodes whose final states are closer than the classifier's state noise
    (RMS over coordinates below `noise`): the pairs q_phi cannot tell apart."""
    flat = states.reshape(states.shape[0], -1).astype(np.float64)
    d2 = ((flat[:, None, :] - flat[None, :, :]) ** 2).mean(-1)
    return d2 < noise * noise


def view_changed(a: np.ndarray, b: np.ndarray, noise: float) -> bool:
    """Does the classifier see a different body: do other episode pairs end close together?"""
    return bool((close_pairs(a, noise) != close_pairs(b, noise)).any())


@dataclass
class Comparison:
    """Per body: relative error and whether the classifier's view changed, for one pair of runs."""

    errors: np.ndarray  # (bodies,)
    view_changes: np.ndarray  # (bodies,) bool

    def summary(self) -> dict[str, float]:
        e = self.errors
        return {"bodies": int(e.size), "median": float(np.median(e)), "p90": float(np.percentile(e, 90)),
                "max": float(e.max()), "view_changed": float(self.view_changes.mean())}


def compare(ref: Rollouts, other: Rollouts, sc: Scenario, valid_only: bool = True) -> Comparison:
    """Compare two rollouts of the same bodies and labels, body by body (invalid episodes dropped)."""
    errs, views = [], []
    for a, b, va, vb in zip(ref.states, other.states, ref.valid, other.valid):
        keep = va & vb if valid_only else np.ones(len(va), dtype=bool)
        if keep.sum() < 2:
            continue
        errs.append(relative_error(a[keep], b[keep]))
        views.append(view_changed(a[keep], b[keep], sc.rollout.state_noise))
    return Comparison(np.array(errs), np.array(views, dtype=bool))


def chaos_rollouts(bodies: list[Morphology], sc: Scenario, labels, terrains, seed: int = 0, **kw) -> Rollouts:
    """Native rollouts of the same episodes started `CHAOS_START` apart (hinge qpos and qvel)."""
    perturbed = dataclasses.replace(sc, rollout=dataclasses.replace(sc.rollout, reset_noise=CHAOS_START))
    return collect(bodies, perturbed, labels[0].shape[0], np.random.default_rng(seed), backend="native",
                   labels=labels, terrains=terrains, reset_noise=True, **kw)
