"""Fitness of every stored body (SPEC sections 1 and 5).

TAME: ``fitness(m) = log(k)^lambda * (log 4 - CE_m)``, k = actuated joints of m, CE_m = mean
per-joint cross entropy of the current q_phi over all of m's valid stored episodes, with fresh
state noise (as in training). ``log(1) = 0``, so a 1-joint body scores 0 for lambda > 0 (and
``0^0 = 1`` for lambda = 0). A body with no valid episode gets ``-inf`` (the lowest rank).

VarEA: the variance of the final states: per body, the variance across its valid episodes of
every state value (population variance, ddof = 0), averaged over the state dimensions (its
limbs' xyz, or the two boxes' xyz). No noise. ``-inf`` without a valid episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn

from .classifier import NUM_CLASSES, ClassifierBuffer, predict
from .scenarios import Scenario

LOG_CLASSES = math.log(NUM_CLASSES)


@dataclass
class FitnessResult:
    """Per body, in buffer order (``body_ids[i]`` is row i)."""

    body_ids: np.ndarray  # (B,) int64
    fitness: np.ndarray  # (B,) float64; -inf for a body with no valid episode
    accuracy: np.ndarray  # (B,) per-joint accuracy; nan without a valid episode
    ce: np.ndarray  # (B,) CE_m; nan without a valid episode
    num_joints: np.ndarray  # (B,) k
    valid_episodes: np.ndarray  # (B,)

    def by_id(self) -> dict[int, float]:
        return {int(b): float(f) for b, f in zip(self.body_ids, self.fitness)}

    def ranking(self) -> np.ndarray:
        """Body ids from best to worst (stable for ties)."""
        return self.body_ids[np.argsort(-self.fitness, kind="stable")]


def tame_fitness_formula(ce: np.ndarray, k: np.ndarray, lam: float) -> np.ndarray:
    """``log(k)^lam * (log 4 - ce)`` elementwise; nan ce -> -inf."""
    ce = np.asarray(ce, dtype=np.float64)
    k = np.asarray(k, dtype=np.float64)
    out = np.power(np.log(k), lam) * (LOG_CLASSES - ce)
    return np.where(np.isnan(ce), -np.inf, out)


def fitness(
    model: nn.Module,
    buffer: ClassifierBuffer,
    sc: Scenario | None = None,
    lam: float | None = None,
    noise_seed: int | torch.Generator | None = 0,
    batch_size: int | None = None,
) -> FitnessResult:
    """TAME fitness of every body in the buffer with the current q_phi (no grad, batched)."""
    sc = buffer.sc if sc is None else sc
    lam = sc.fitness.lam if lam is None else float(lam)
    ce, correct, labelled, body = predict(model, buffer, None, noise_seed, batch_size)
    B = buffer.n_bodies
    ce_sum = torch.zeros(B, dtype=torch.float64, device=ce.device).index_add_(0, body, ce.sum(1))
    cor_sum = torch.zeros(B, dtype=torch.float64, device=ce.device).index_add_(0, body, correct.sum(1).double())
    count = torch.zeros(B, dtype=torch.float64, device=ce.device).index_add_(0, body, labelled.sum(1).double())
    eps = torch.zeros(B, dtype=torch.int64, device=ce.device).index_add_(0, body, torch.ones_like(body))
    count_np = count.cpu().numpy()
    with np.errstate(invalid="ignore", divide="ignore"):
        ce_m = np.where(count_np > 0, ce_sum.cpu().numpy() / count_np, np.nan)
        acc = np.where(count_np > 0, cor_sum.cpu().numpy() / count_np, np.nan)
    k = buffer.num_joints.cpu().numpy()
    return FitnessResult(
        body_ids=buffer.body_ids.cpu().numpy().copy(),
        fitness=tame_fitness_formula(ce_m, k, lam),
        accuracy=acc,
        ce=ce_m,
        num_joints=k.copy(),
        valid_episodes=eps.cpu().numpy(),
    )


def variance_fitness(buffer: ClassifierBuffer) -> FitnessResult:
    """VarEA fitness: mean over state dims of the across-episode variance of the final state."""
    B = buffer.n_bodies
    idx = buffer.valid_indices().cpu()
    body = buffer.sample_body.cpu().index_select(0, idx)
    st = buffer.states.cpu().index_select(0, idx).double()  # (n, Kmax, 3), padded rows are 0
    n = torch.zeros(B, dtype=torch.float64).index_add_(0, body, torch.ones(idx.shape[0], dtype=torch.float64))
    s1 = torch.zeros(B, *st.shape[1:], dtype=torch.float64).index_add_(0, body, st)
    mean = s1 / n.clamp_min(1)[:, None, None]
    dev = st - mean.index_select(0, body)  # two-pass variance: no cancellation
    s2 = torch.zeros_like(s1).index_add_(0, body, dev * dev)
    var = s2 / n.clamp_min(1)[:, None, None]  # (B, Kmax, 3)
    if buffer.sc.rollout.state == "bodies":
        rows = buffer.num_nodes.cpu()
    else:
        rows = torch.full((B,), 2, dtype=torch.int64)
    mask = (torch.arange(buffer.kmax)[None, :] < rows[:, None]).double()  # (B, Kmax)
    score = (var.sum(-1) * mask).sum(-1) / (3.0 * rows.double())
    has = n.numpy() > 0
    return FitnessResult(
        body_ids=buffer.body_ids.cpu().numpy().copy(),
        fitness=np.where(has, score.numpy(), -np.inf),
        accuracy=np.full(B, np.nan),
        ce=np.full(B, np.nan),
        num_joints=buffer.num_joints.cpu().numpy().copy(),
        valid_episodes=n.numpy().astype(np.int64),
    )


__all__ = ["FitnessResult", "LOG_CLASSES", "fitness", "tame_fitness_formula", "variance_fitness"]
