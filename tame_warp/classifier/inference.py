"""q_phi's per-joint cross entropy and correctness on stored samples (what fitness is made of)."""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from .buffer import ClassifierBuffer, PackedEdges, unpack
from .config import IGNORE_INDEX, NUM_CLASSES, ClassifierConfig, packs
from .trainer import as_generator


@torch.no_grad()
def predict(
    model: nn.Module,
    buffer: ClassifierBuffer,
    idx: torch.Tensor | None = None,
    noise_seed: int | torch.Generator | None = 0,
    batch_size: int | None = None,
    layout: str = "auto",
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-joint cross entropy and correctness of the samples `idx` (default: all valid), with
    fresh state noise drawn from `noise_seed` (an int, a generator, or None for a random seed).
    Batched (`batch_size`, default ``ClassifierConfig.eval_batch_size``), no grad, in the model's
    precision, on packed or padded graphs (`layout`, `config.packs`: the same numbers).

    Returns (ce (n, Jmax) float64 with 0 at unlabelled joints, correct (n, Jmax) bool,
    labelled (n, Jmax) bool, body (n,) buffer body indices).
    """
    device = next(model.parameters()).device
    packed = packs(layout, device) and getattr(model, "kind", "") == "gnn"
    batch_size = batch_size or ClassifierConfig.eval_batch_size
    idx = buffer.valid_indices() if idx is None else idx
    idx = idx.to(device)
    gen = as_generator(noise_seed, device)
    was_training = model.training
    model.eval()
    ces, cors, labs, bodies = [], [], [], []
    for lo in range(0, int(idx.shape[0]), batch_size):
        x, adj, labels, body = buffer.batch(idx[lo : lo + batch_size], gen, packed=packed)
        logits = model(x, adj)
        ce = F.cross_entropy(
            logits.reshape(-1, NUM_CLASSES), labels.reshape(-1), ignore_index=IGNORE_INDEX, reduction="none"
        ).reshape(labels.shape)
        labelled = labels != IGNORE_INDEX
        correct = (logits.argmax(-1) == labels) & labelled
        if isinstance(adj, PackedEdges):  # back to (n, Jmax): padding unlabelled, ce 0
            ce, correct, labelled = unpack(ce, adj), unpack(correct, adj, False), unpack(labelled, adj, False)
        ces.append(ce.double())
        cors.append(correct)
        labs.append(labelled)
        bodies.append(body)
    model.train(was_training)
    if not ces:
        j = buffer.jmax
        none = torch.zeros(0, j, dtype=torch.bool, device=device)
        return none.double(), none, none, torch.zeros(0, dtype=torch.int64, device=device)
    return torch.cat(ces), torch.cat(cors), torch.cat(labs), torch.cat(bodies)
