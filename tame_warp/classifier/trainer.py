"""Training q_phi: the `Trainer` (the model, its Adam, and the captured CUDA step or the compiled
forward) and `train_step`, the one step both the eager and the graphed paths run.

Adam, shuffled minibatches over all valid samples, fresh state noise per batch. Every batch has
exactly ``batch_size`` samples: the last one of an epoch is padded with repeats whose labels are
all -100, which changes nothing (the loss is the mean over labelled joints) but keeps shapes fixed
(compile / CUDA graphs). On CUDA with ``cuda_graphs`` the padded step is captured once as a CUDA
graph and replayed per batch (at batch 128 eager is launch-bound); elsewhere it runs eagerly.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ..scenarios import Scenario
from .buffer import ClassifierBuffer, PackedEdges
from .config import IGNORE_INDEX, NUM_CLASSES, ClassifierConfig, step_layout
from .models import make_model


@dataclass
class TrainStats:
    loss: float  # mean per-joint cross entropy over the epochs' batches (weighted by labelled joints)
    accuracy: float  # per-joint accuracy over the same
    seconds: float
    samples_per_s: float  # samples (graphs) processed per second
    epochs: int
    batches: int
    samples: int  # valid samples per epoch
    last_epoch_loss: float = float("nan")
    last_epoch_accuracy: float = float("nan")


def as_generator(
    gen: torch.Generator | np.random.Generator | int | None, device: torch.device | str = "cpu"
) -> torch.Generator:
    """A torch.Generator from a torch.Generator, a numpy Generator (draws a seed), an int seed or None."""
    if isinstance(gen, torch.Generator):
        return gen
    g = torch.Generator(device=device)
    if isinstance(gen, np.random.Generator):
        g.manual_seed(int(gen.integers(0, 2**63 - 1)))
    elif gen is None:
        g.seed()
    else:
        g.manual_seed(int(gen))
    return g


class StepInputs:
    """What a training step reads and adds to, at fixed addresses (a captured step reads them by
    address): the batch's sample indices, which of its rows are real (the last batch of an epoch
    is padded with repeats) and the running sums (loss x labelled joints, correct, labelled)."""

    def __init__(self, batch_size: int, device: torch.device):
        self.idx = torch.zeros(batch_size, dtype=torch.int64, device=device)
        self.keep = torch.ones(batch_size, dtype=torch.bool, device=device)
        self.sums = torch.zeros(3, dtype=torch.float64, device=device)
        self.all_kept = True  # skips refilling `keep` on every unpadded batch

    def load(self, idx: torch.Tensor, pad: int) -> None:
        """The next batch: `idx` (batch_size,), its last `pad` rows repeats."""
        self.idx.copy_(idx)
        if pad:
            self.keep[: idx.shape[0] - pad].fill_(True)
            self.keep[idx.shape[0] - pad :].fill_(False)
        elif not self.all_kept:
            self.keep.fill_(True)
        self.all_kept = not pad


def train_step(
    forward: Callable[..., torch.Tensor],
    optimizer: torch.optim.Optimizer,
    buffer: ClassifierBuffer,
    inputs: StepInputs,
    generator: torch.Generator | None,
    packed: bool = False,
) -> None:
    """One Adam step on the samples ``inputs.idx``: gather them from the buffer with fresh state
    noise from `generator` (None: the device's default generator, from which a replayed CUDA
    graph draws fresh numbers), cross entropy over the kept rows' labelled joints, backward, Adam.
    packed: the batch's real joints only (the same mean over the same joints). The loss, correct
    and count sums are added to ``inputs.sums`` on the device (no host sync)."""
    optimizer.zero_grad(set_to_none=True)
    x, adj, labels, _ = buffer.batch(inputs.idx, generator, packed=packed)
    keep = inputs.keep[adj.sample] if isinstance(adj, PackedEdges) else inputs.keep[:, None]
    labels = torch.where(keep, labels, torch.full_like(labels, IGNORE_INDEX))
    logits = forward(x, adj)
    flat = labels.reshape(-1)
    loss = F.cross_entropy(logits.reshape(-1, NUM_CLASSES), flat, ignore_index=IGNORE_INDEX)
    loss.backward()
    optimizer.step()
    with torch.no_grad():
        mask = flat != IGNORE_INDEX
        count = mask.sum().double()
        right = ((logits.detach().reshape(-1, NUM_CLASSES).argmax(-1) == flat) & mask).sum().double()
        inputs.sums += torch.stack([loss.detach().double() * count, right, count])


def graph_key(buffer: ClassifierBuffer, optimizer: torch.optim.Optimizer, batch_size: int, model: nn.Module) -> tuple:
    """Everything a captured step reads or writes by address: buffer storage, parameters, Adam state."""
    state = [v.data_ptr() for st in optimizer.state.values() for v in st.values() if torch.is_tensor(v)]
    return (
        id(buffer),
        id(optimizer),
        batch_size,
        *(t.data_ptr() for t in buffer.storage.values()),
        *(p.data_ptr() for p in model.parameters()),
        *state,
    )


class GraphedStep:
    """`train_step` captured as one CUDA graph (its state noise from the default CUDA generator),
    replayed per batch. Valid while the buffer's storage, the parameters and Adam's state stay
    where they were at capture (`key`)."""

    def __init__(self, model: nn.Module, buffer: ClassifierBuffer, optimizer: torch.optim.Optimizer, batch_size: int):
        dev = next(model.parameters()).device
        self.inputs = StepInputs(batch_size, dev)
        self.inputs.idx.copy_(buffer.valid_indices()[:1].expand(batch_size))
        # warm-up steps on a side stream (CUDA graphs need it), then every parameter and Adam
        # state is put back: warm-up must not train
        saved = [p.detach().clone() for p in model.parameters()]
        saved_state = {
            k: {n: (v.clone() if torch.is_tensor(v) else v) for n, v in st.items()} for k, st in optimizer.state.items()
        }
        side = torch.cuda.Stream(device=dev)
        side.wait_stream(torch.cuda.current_stream(dev))
        with torch.cuda.stream(side):
            for _ in range(3):
                train_step(model, optimizer, buffer, self.inputs, None)
        torch.cuda.current_stream(dev).wait_stream(side)
        self.graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(self.graph):
            train_step(model, optimizer, buffer, self.inputs, None)
        with torch.no_grad():
            for p, v in zip(model.parameters(), saved):
                p.copy_(v)
            for k, st in optimizer.state.items():
                old = saved_state.get(k)
                for n, v in st.items():
                    if torch.is_tensor(v):
                        v.copy_(old[n]) if old is not None else v.zero_()
        self.inputs.sums.zero_()
        self.key = graph_key(buffer, optimizer, batch_size, model)

    def run(self, idx: torch.Tensor, pad: int) -> None:
        self.inputs.load(idx, pad)
        self.graph.replay()


class Trainer:
    """q_phi and what trains it: the model, its Adam (kept across `train` calls until `reset`;
    `state_dict` is what a run checkpoints) and, on CUDA with ``cuda_graphs``, the captured step
    (re-captured when the buffer grows), else the forward the eager step calls (the model, or
    ``torch.compile`` of it with ``compile``). The model stays on the device it came on."""

    def __init__(self, model: nn.Module, cfg: ClassifierConfig | None = None):
        self.model = model
        self.cfg = (cfg or ClassifierConfig()).validate()
        self.device = next(model.parameters()).device
        self.packed, self.graphed = step_layout(
            self.cfg.layout, self.device, self.cfg.cuda_graphs, getattr(model, "kind", "")
        )
        self.forward = torch.compile(model, mode="default", dynamic=False) if self.cfg.compile else model
        self.optimizer = self.new_optimizer()
        self.graph: GraphedStep | None = None

    @classmethod
    def fresh(
        cls,
        buffer_or_sc: ClassifierBuffer | Scenario,
        cfg: ClassifierConfig | None = None,
        seed: int | None = None,
        device: torch.device | str = "cpu",
    ) -> Trainer:
        """A new q_phi (`make_model`) with a new Adam."""
        return cls(make_model(buffer_or_sc, cfg, seed, device), cfg)

    def new_optimizer(self) -> torch.optim.Adam:
        fused = self.device.type in ("cpu", "cuda")
        # capturable: Adam's step counter lives on the device, so a CUDA graph can replay it
        return torch.optim.Adam(self.model.parameters(), lr=self.cfg.lr, fused=fused, capturable=self.graphed)

    def reset(self, seed: int | None = None) -> None:
        """SPEC 4's re-initialisation, in place: the weights `make_model` draws from `seed` (on
        the CPU, then copied to the model's device), a fresh Adam, no captured step."""
        if seed is not None:
            torch.manual_seed(seed)
        initial = copy.deepcopy(self.model).cpu()
        initial.reset_parameters()  # type: ignore[operator]  # draws in construction order: make_model's numbers
        self.model.load_state_dict(initial.state_dict())
        self.optimizer = self.new_optimizer()
        self.graph = None

    def state_dict(self) -> dict[str, Any]:
        """The weights and Adam's state, under the keys a run checkpoint stores them by."""
        return {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.graph = None

    def captured_step(self, buffer: ClassifierBuffer) -> GraphedStep:
        """The captured step for this buffer, captured again if anything it reads has moved."""
        batch_size = self.cfg.batch_size
        if self.graph is None or self.graph.key != graph_key(buffer, self.optimizer, batch_size, self.model):
            self.graph = GraphedStep(self.model, buffer, self.optimizer, batch_size)
        return self.graph

    def train(
        self,
        buffer: ClassifierBuffer,
        epochs: int,
        generator: torch.Generator | np.random.Generator | int | None = None,
    ) -> TrainStats:
        """`epochs` passes over every valid sample of `buffer` in minibatches of ``batch_size``,
        shuffled by `generator`, which also draws the state noise (on CUDA graphs: seeds the
        default CUDA generator the graph draws it from)."""
        if self.cfg.threads:
            torch.set_num_threads(int(self.cfg.threads))
        gen = as_generator(generator, self.device)
        batch_size = self.cfg.batch_size
        self.model.train()
        t0 = time.perf_counter()
        valid = buffer.valid_indices().to(self.device)
        n = int(valid.shape[0])
        if self.graphed and n:  # capturing needs a valid sample to warm up on
            step = self.captured_step(buffer)
            inputs, run = step.inputs, step.run
            # drawn from a copy of the caller's generator, so the shuffles stay the eager path's
            state = gen.get_state()
            torch.cuda.manual_seed(int(torch.randint(0, 2**62, (1,), generator=gen, device=gen.device).item()))
            gen.set_state(state)
        else:
            inputs = StepInputs(batch_size, self.device)

            def run(idx: torch.Tensor, pad: int) -> None:
                inputs.load(idx, pad)
                train_step(self.forward, self.optimizer, buffer, inputs, gen, self.packed)

        total = torch.zeros(3, dtype=torch.float64, device=self.device)
        last = total
        batches = 0
        for _ in range(epochs if n else 0):
            perm = valid[torch.randperm(n, generator=gen, device=self.device)]
            inputs.sums.zero_()
            for lo in range(0, n, batch_size):
                idx = perm[lo : lo + batch_size]
                pad = batch_size - idx.shape[0]
                if pad:
                    idx = torch.cat([idx, idx[:1].expand(pad)])
                run(idx, pad)
                batches += 1
            last = inputs.sums.clone()
            total += last
        secs = time.perf_counter() - t0
        (loss_sum, right, count), (ep_loss, ep_right, ep_count) = total.tolist(), last.tolist()
        c = max(count, 1.0)
        stats = TrainStats(
            loss=loss_sum / c if batches else float("nan"),
            accuracy=right / c if batches else float("nan"),
            seconds=secs,
            samples_per_s=(n * epochs / secs) if secs > 0 and n else 0.0,
            epochs=epochs,
            batches=batches,
            samples=n,
        )
        if ep_count > 0:
            stats.last_epoch_loss, stats.last_epoch_accuracy = ep_loss / ep_count, ep_right / ep_count
        return stats
