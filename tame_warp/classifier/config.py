"""The classifier's settings and constants: label classes, padding, model kinds and precisions."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..kernels.tables import NUM_PRIMITIVES
from ..scenarios import Scenario

NUM_CLASSES = NUM_PRIMITIVES  # q_phi names which primitive a joint executed
IGNORE_INDEX = -100
STATE_DIM = 6  # per joint: two xyz
MODELS = ("auto", "gnn", "mlp")
AGGRS = ("add", "mean")  # PyG's names: "add" sums over incoming edges
PRECISIONS = ("auto", "fp32", "bf16")
LAYOUTS = ("auto", "packed", "padded")


def packs(layout: str, device, graphed: bool = False) -> bool:
    """Whether q_phi computes on packed graphs (only the batch's real joints) or on graphs padded
    to Jmax. auto: packed, except where a step is captured as a CUDA graph (static shapes), and on
    CUDA devices, where padding has not been measured to cost anything."""
    if layout not in LAYOUTS:
        raise ValueError(f"classifier.layout: {layout!r} is not one of {', '.join(LAYOUTS)}")
    if layout != "auto":
        return layout == "packed"
    import torch

    return not graphed and torch.device(device).type == "cpu"


def step_layout(layout: str, device, cuda_graphs: bool, kind: str = "gnn") -> tuple[bool, bool]:
    """(packed, graphed) of a training step: a captured CUDA graph needs static shapes, so packed
    batches (layout=packed on CUDA) run eagerly; auto keeps the captured padded step on CUDA."""
    import torch

    can_graph = bool(cuda_graphs and torch.device(device).type == "cuda")
    packed = packs(layout, device, can_graph) and kind == "gnn"
    return packed, can_graph and not packed


def resolve_model_kind(sc: Scenario, model: str = "auto") -> str:
    if model not in MODELS:
        raise ValueError(f"model: {model!r} is not one of {', '.join(MODELS)}")
    if model == "auto":
        return "mlp" if sc.morphology.fixed_structure else "gnn"
    return model


@dataclass(frozen=True)
class ClassifierConfig:
    """Classifier settings (SPEC section 4 defaults). `precision='auto'`: bf16 on CPUs with native
    bf16 (shown rank-safe in docs/benchmarks.md), fp32 elsewhere."""

    model: str = "auto"  # auto (mlp for fixed-structure scenarios, else gnn) | gnn | mlp
    hidden: int = 192
    layers: int = 3
    # SPEC 4: GraphConv's sum over the doubled line-graph edges (the release); "mean" = the paper's
    # "averaged" (Appendix G), kept as an option
    aggr: str = "add"
    precision: str = "auto"
    fused: bool = True  # widening layer: one matmul [x, Ax] @ [W_root; W_rel]; others: A (x W_rel)
    # packed: a batch's graphs end to end, only real joints (GraphConv as a sum over its edges);
    # padded: every graph padded to Jmax (batched matmuls); auto: `packs`
    layout: str = "auto"
    lr: float = 1e-3
    batch_size: int = 128
    eval_batch_size: int = 4096
    compile: bool = False  # torch.compile the model (measured on CPU: 0.67-0.72x of eager, see benchmarks)
    # CUDA only (ignored on CPU): the whole training step (batch gather, noise, forward, backward,
    # Adam) is one captured CUDA graph replayed per batch; at batch 128 eager is launch-bound
    cuda_graphs: bool = True
    # torch.set_num_threads before training (None: leave as is). bf16 gains ~nothing from a second
    # core here; on a shared 2-core box threads=1 (or OMP_WAIT_POLICY=PASSIVE) avoids OpenMP
    # spin-wait collapses (docs/benchmarks.md).
    threads: int | None = None

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> ClassifierConfig:
        data = dict(data or {})
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"classifier.{unknown[0]}: unknown key; allowed: {', '.join(sorted(names))}")
        cfg = cls(**data)
        cfg.validate()
        return cfg

    def validate(self) -> ClassifierConfig:
        if self.model not in MODELS:
            raise ValueError(f"classifier.model: {self.model!r} is not one of {', '.join(MODELS)}")
        if self.aggr not in AGGRS:
            raise ValueError(f"classifier.aggr: {self.aggr!r} is not one of {', '.join(AGGRS)}")
        if self.layout not in LAYOUTS:
            raise ValueError(f"classifier.layout: {self.layout!r} is not one of {', '.join(LAYOUTS)}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"classifier.precision: {self.precision!r} is not one of {', '.join(PRECISIONS)}")
        for key in ("hidden", "layers", "batch_size", "eval_batch_size"):
            if int(getattr(self, key)) < 1:
                raise ValueError(f"classifier.{key}: must be >= 1, got {getattr(self, key)}")
        if not self.lr > 0:
            raise ValueError(f"classifier.lr: must be > 0, got {self.lr}")
        return self
