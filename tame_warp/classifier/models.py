"""q_phi's networks on padded or packed batches, and the precision they compute in.

- `GraphClassifier`: 3 x GraphConv (Morris et al. 2019) width 192, ReLU after each, Linear to 4
  classes, on padded batches (batched matmuls) or packed ones (a batch's real joints end to end,
  the aggregation an index_add over its edges: no work on padding). Either forward is exactly
  torch_geometric's GraphConv
  (``out = lin_root(x) + lin_rel(aggr_{j in N(i)} x_j)``); `GraphClassifier.to_pyg` copies the
  weights into a PyG model (`PygGraphClassifier`) for the equivalence test. Aggregation (SPEC
  sections 4 and 8): sum (``add``, GraphConv's default) over the line graph's doubled edge list,
  so each neighbour counts twice, as in the release that produced Table 1; ``aggr="mean"`` (the
  paper's wording, "averaged") stays available as a key, off by default, and is unchanged by the
  doubling.
- `MLPClassifier`: the cheetah variant (fixed structure): flat body features + the whole final
  state -> per-joint 4-way logits.

Precision: ``fp32`` or ``bf16``. bf16 keeps fp32 master weights and Adam state; the forward casts
weights and activations to bfloat16 explicitly (AMX/avx512-bf16 matmuls through oneDNN) and the
logits back to fp32 for the loss. docs/benchmarks.md ("Classifier training (CPU)") has the
timings and the fitness-ranking agreement with fp32 that justify it as the default on CPUs with
native bf16.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from ..morphology import feature_dim, flat_dim
from ..scenarios import Scenario, max_joints
from .buffer import ClassifierBuffer, PackedEdges, state_slots
from .config import AGGRS, NUM_CLASSES, PRECISIONS, STATE_DIM, ClassifierConfig, resolve_model_kind


def bf16_supported() -> bool:
    """Native bf16 matmuls on this CPU (AMX or avx512-bf16), i.e. bf16 is a speed-up, not an emulation."""
    try:
        return bool(torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported())
    except Exception:  # pragma: no cover - older torch
        return False


def resolve_precision(precision: str = "auto", device: torch.device | str = "cpu") -> str:
    if precision not in PRECISIONS:
        raise ValueError(f"precision: {precision!r} is not one of {', '.join(PRECISIONS)}")
    if precision != "auto":
        return precision
    dev = torch.device(device)
    if dev.type == "cpu":
        return "bf16" if bf16_supported() else "fp32"
    return "fp32"


@dataclass
class EdgeOperator:
    """A packed batch's weighted edges as a sparse matrix (CSR, rows = destination nodes) and its
    transpose: the sum over incoming edges is one sparse-dense product, forward and backward.
    On a 2-core EPYC (AVX2, one thread) a training step on 128 graphs of ~7-joint bodies takes
    25.3 ms this way against 28.4 ms with index_select + index_add (docs/benchmarks.md)."""

    a: torch.Tensor  # (nodes, nodes) sparse CSR: a[i, j] = weight of edge j -> i
    at: torch.Tensor  # its transpose, for the backward

    @classmethod
    def of(cls, edges: PackedEdges, weight: torch.Tensor) -> EdgeOperator:
        """Edges sorted by destination (as `pack` makes them), with these weights."""
        n = edges.nodes

        def csr(rows: torch.Tensor, cols: torch.Tensor, vals: torch.Tensor) -> torch.Tensor:
            crow = torch.zeros(n + 1, dtype=torch.int64, device=rows.device)
            torch.cumsum(torch.bincount(rows, minlength=n), 0, out=crow[1:])
            with warnings.catch_warnings():  # torch calls CSR tensors "beta" once per process; the
                # two products used here are checked against the index path and PyG (tests)
                warnings.simplefilter("ignore", UserWarning)
                return torch.sparse_csr_tensor(crow, cols, vals, (n, n), check_invariants=False)

        by_src = torch.argsort(edges.src, stable=True)
        return cls(
            csr(edges.dst, edges.src, weight),
            csr(edges.src.index_select(0, by_src), edges.dst.index_select(0, by_src), weight.index_select(0, by_src)),
        )


class SparseAggregate(torch.autograd.Function):
    """a @ h with the gradient at @ g (torch would transpose the CSR matrix on every backward)."""

    @staticmethod
    def forward(ctx, op: EdgeOperator, h: torch.Tensor) -> torch.Tensor:
        ctx.op = op
        return torch.sparse.mm(op.a, h)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[None, torch.Tensor]:
        return None, torch.sparse.mm(ctx.op.at, grad.contiguous())


def sparse_supported(dtype: torch.dtype) -> bool:
    """torch's CPU sparse-dense product has no bfloat16 kernel: bf16 aggregates by index_add."""
    return dtype == torch.float32


def aggregate(
    adj: torch.Tensor | PackedEdges | EdgeOperator, weight: torch.Tensor | None, h: torch.Tensor
) -> torch.Tensor:
    """sum_{j -> i} w_ji h_j: a batched matmul on padded graphs, a sparse product over the edges
    of packed ones (`EdgeOperator`), or a weighted index_add over them (`PackedEdges`,
    `weight`: the edges' weights in h's dtype)."""
    if isinstance(adj, EdgeOperator):
        return SparseAggregate.apply(adj, h)
    if isinstance(adj, PackedEdges):
        assert weight is not None, "packed edges carry their weights"
        msg = h.index_select(0, adj.src) * weight[:, None]
        return torch.zeros_like(h).index_add_(0, adj.dst, msg)
    return torch.bmm(adj, h)


class DenseGraphConv(nn.Module):
    """torch_geometric.nn.GraphConv on a padded batch (x (n, J, F), adj (n, J, J)) or a packed one
    (x (nodes, F), adj a `PackedEdges`).

    ``out_i = W_root x_i + W_rel aggr_{j -> i} x_j + b`` with aggr = sum (``add``) or mean over
    incoming edges (0 for a node without any: PyG's empty-segment value). Parameter names match
    PyG's (``lin_rel`` carries the bias, ``lin_root`` has none) so state dicts transfer.
    """

    def __init__(self, in_dim: int, out_dim: int):
        super().__init__()
        self.lin_rel = nn.Linear(in_dim, out_dim, bias=True)
        self.lin_root = nn.Linear(in_dim, out_dim, bias=False)

    def reset_parameters(self) -> None:
        self.lin_rel.reset_parameters()
        self.lin_root.reset_parameters()

    def forward(
        self,
        x: torch.Tensor,
        adj: torch.Tensor | PackedEdges | EdgeOperator,
        fused: bool = True,
        dtype: torch.dtype | None = None,
        weight: torch.Tensor | None = None,
    ) -> torch.Tensor:
        w_root: torch.Tensor = self.lin_root.weight
        w_rel: torch.Tensor = self.lin_rel.weight
        b: torch.Tensor = self.lin_rel.bias
        if fused and w_rel.shape[1] >= w_rel.shape[0]:
            # square/narrowing layers: aggregate after transforming, A (x W_rel^T) = (A x) W_rel^T
            # (linearity; only rounding differs), which skips the [x, Ax] concatenation and its
            # backward: 3.9 vs 5.2 ms per 128-graph batch (bf16, 2 threads, this CPU)
            if dtype is not None:
                w_root, w_rel, b = w_root.to(dtype), w_rel.to(dtype), b.to(dtype)
            return F.linear(x, w_root, b) + aggregate(adj, weight, F.linear(x, w_rel))
        agg = aggregate(adj, weight, x)
        if fused:
            w = torch.cat([w_root, w_rel], dim=1)
            if dtype is not None:
                w, b = w.to(dtype), b.to(dtype)
            return F.linear(torch.cat([x, agg], dim=-1), w, b)
        if dtype is not None:
            w_root, w_rel, b = w_root.to(dtype), w_rel.to(dtype), b.to(dtype)
        return F.linear(x, w_root) + F.linear(agg, w_rel, b)


def _dtype_of(precision: str) -> torch.dtype | None:
    return torch.bfloat16 if precision == "bf16" else None


class GraphClassifier(nn.Module):
    """q_phi: ``layers`` x GraphConv(hidden) + ReLU, then Linear(hidden, 4), on padded dense graphs."""

    kind = "gnn"

    def __init__(
        self,
        in_dim: int,
        hidden: int = 192,
        layers: int = 3,
        aggr: str = "add",
        precision: str = "fp32",
        fused: bool = True,
    ):
        super().__init__()
        if aggr not in AGGRS:
            raise ValueError(f"aggr: {aggr!r} is not one of {', '.join(AGGRS)}")
        self.in_dim, self.hidden, self.aggr, self.fused = in_dim, hidden, aggr, fused
        self.precision = resolve_precision(precision)
        dims = [in_dim] + [hidden] * layers
        self.convs = nn.ModuleList([DenseGraphConv(a, b) for a, b in zip(dims[:-1], dims[1:])])
        self.head = nn.Linear(hidden, NUM_CLASSES)

    def reset_parameters(self) -> None:
        for c in self.convs:
            c.reset_parameters()  # type: ignore[operator]  # ModuleList items are DenseGraphConv
        self.head.reset_parameters()

    def forward(self, x: torch.Tensor, adj: torch.Tensor | PackedEdges) -> torch.Tensor:
        """x (n, J, in_dim), adj (n, J, J) edge counts -> logits (n, J, 4) float32; or packed:
        x (nodes, in_dim), adj a `PackedEdges` -> logits (nodes, 4).

        ``add``: edge counts are used as they are (a doubled edge weighs 2); ``mean``: divided by
        the node's incoming count, so doubling every edge changes nothing."""
        dtype = _dtype_of(self.precision)
        h = x if dtype is None else x.to(dtype)
        weight = None
        a: torch.Tensor | PackedEdges | EdgeOperator = adj
        if isinstance(adj, PackedEdges):
            weight = adj.weight
            if self.aggr == "mean":
                deg = torch.zeros(adj.nodes, dtype=weight.dtype, device=weight.device).index_add_(0, adj.dst, weight)
                weight = weight / deg.index_select(0, adj.dst).clamp_min(1.0)
            weight = weight if dtype is None else weight.to(dtype)
            if sparse_supported(weight.dtype):
                a = EdgeOperator.of(adj, weight)  # one operator for every layer
        else:
            if self.aggr == "mean":
                adj = adj / adj.sum(dim=-1, keepdim=True).clamp_min(1.0)
            a = adj if dtype is None else adj.to(dtype)
        for conv in self.convs:
            h = F.relu(conv(h, a, self.fused, dtype, weight))
        w: torch.Tensor = self.head.weight
        b: torch.Tensor = self.head.bias
        if dtype is not None:
            w, b = w.to(dtype), b.to(dtype)
        return F.linear(h, w, b).float()

    def to_pyg(self) -> nn.Module:
        """A torch_geometric model (GraphConv layers) with these weights, fp32, for checks."""
        return PygGraphClassifier(self)


class PygGraphClassifier(nn.Module):
    """The reference: torch_geometric's GraphConv layers (sparse edge lists) holding a
    `GraphClassifier`'s weights in fp32; one graph per call."""

    def __init__(self, dense: GraphClassifier):
        super().__init__()
        # imported here: PyG is only the tests' and benchmarks' reference, and slow to import
        from torch_geometric.nn import GraphConv

        self.convs = nn.ModuleList()
        for c in dense.convs:
            assert isinstance(c, DenseGraphConv)
            g = GraphConv(c.lin_rel.in_features, c.lin_rel.out_features, aggr=dense.aggr)
            g.load_state_dict({k: v.detach().float().clone() for k, v in c.state_dict().items()})
            self.convs.append(g)
        self.head = nn.Linear(dense.hidden, NUM_CLASSES)
        self.head.load_state_dict({k: v.detach().float().clone() for k, v in dense.head.state_dict().items()})

    def forward(self, x: torch.Tensor, edge_index: torch.Tensor) -> torch.Tensor:
        for c in self.convs:
            x = F.relu(c(x, edge_index))
        return self.head(x)


class MLPClassifier(nn.Module):
    """Cheetah variant: [flat body features, whole final state] -> MLP -> (n, Jmax, 4) logits."""

    kind = "mlp"

    def __init__(self, in_dim: int, num_joints: int, hidden: int = 192, layers: int = 3, precision: str = "fp32"):
        super().__init__()
        self.in_dim, self.num_joints, self.hidden = in_dim, num_joints, hidden
        self.precision = resolve_precision(precision)
        dims = [in_dim] + [hidden] * layers
        self.lins = nn.ModuleList([nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:])])
        self.head = nn.Linear(hidden, num_joints * NUM_CLASSES)

    def reset_parameters(self) -> None:
        for m in [*self.lins, self.head]:
            m.reset_parameters()

    def forward(self, x: torch.Tensor, adj: torch.Tensor | None = None) -> torch.Tensor:
        dtype = _dtype_of(self.precision)
        h = x if dtype is None else x.to(dtype)
        for lin in [*self.lins, self.head]:
            w, b = lin.weight, lin.bias
            if dtype is not None:
                w, b = w.to(dtype), b.to(dtype)
            h = F.linear(h, w, b)
            if lin is not self.head:
                h = F.relu(h)
        return h.float().reshape(x.shape[0], self.num_joints, NUM_CLASSES)


def make_model(
    buffer_or_sc: ClassifierBuffer | Scenario,
    cfg: ClassifierConfig | None = None,
    seed: int | None = None,
    device: torch.device | str = "cpu",
) -> nn.Module:
    """A fresh q_phi for a scenario, its weights drawn from `seed` (torch's global generator;
    None: its current state) on the CPU before moving to `device`, so a seed gives the same
    weights on every device."""
    cfg = (cfg or ClassifierConfig()).validate()
    if isinstance(buffer_or_sc, ClassifierBuffer):
        sc, kind = buffer_or_sc.sc, buffer_or_sc.kind
    else:
        sc, kind = buffer_or_sc, resolve_model_kind(buffer_or_sc, cfg.model)
    precision = resolve_precision(cfg.precision, device)
    if seed is not None:
        torch.manual_seed(seed)
    model: nn.Module
    if kind == "gnn":
        model = GraphClassifier(feature_dim(sc) + STATE_DIM, cfg.hidden, cfg.layers, cfg.aggr, precision, cfg.fused)
    else:
        model = MLPClassifier(flat_dim(sc) + 3 * state_slots(sc), max_joints(sc), cfg.hidden, cfg.layers, precision)
    return model.to(device)
