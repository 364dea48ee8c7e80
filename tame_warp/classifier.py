"""The TAME classifier q_phi(a_j | s_T, m) (SPEC section 4): data buffer, models, training.

Everything runs on fixed-shape, padded, dense tensors so that a minibatch is a handful of
``index_select`` calls (no per-batch Python collation) and the forward is batched matmuls:

- `ClassifierBuffer` holds every (body, episode) sample ever collected. Per body (static): the
  line-graph node features padded to ``Jmax`` joints, a node mask, the dense adjacency
  ``(Jmax, Jmax)`` (edge counts, ``adj[i, j]`` = edges j -> i: 2 for a neighbour, since the
  line graph lists every edge twice) and, per joint, the rows of the
  final state to read (parent body, child body). Per sample: the final state ``(Kmax, 3)``,
  labels ``(Jmax,)`` with -100 padding, and the validity flag. Samples point to their body by
  index, so a body's graph is stored once and shared by its episodes.
- `GraphClassifier`: 3 x GraphConv (Morris et al. 2019) width 192, ReLU after each, Linear to 4
  classes. The dense forward is exactly torch_geometric's GraphConv
  (``out = lin_root(x) + lin_rel(aggr_{j in N(i)} x_j)``); `GraphClassifier.to_pyg` copies the
  weights into a PyG model for the equivalence test. Aggregation (SPEC sections 4 and 8): sum
  (``add``, GraphConv's default) over the line graph's doubled edge list, so each neighbour
  counts twice, as in the release that produced Table 1; ``aggr="mean"`` (the paper's wording,
  "averaged") stays available as a key, off by default, and is unchanged by the doubling.
- `MLPClassifier`: the cheetah variant (fixed structure): flat body features + the whole final
  state -> per-joint 4-way logits.
- `train`: Adam, shuffled minibatches over all valid samples, fresh state noise per batch.

Per-joint input (SPEC section 4): ``[line-graph node features | state of the joint's two
bodies]``: ``bodies`` state: parent xyz then child xyz, the rows of s_T as the rollout records
them (SPEC section 3), gathered by `morphology.joint_bodies`. A joint whose parent is the world
(a root carrying a joint, which no scenario's bodies have) reads a constant (0, 0, 0), not part
of s_T and without noise; a root without a joint (locomotion, an arm's base capsule, SPEC section 2) has no row and
its children read its s_T row like any other parent. ``boxes`` state (push): the 6 box
coordinates for every joint.

State noise is added to s_T, before it is given to the joints (SPEC: "noise added when the
classifier sees a state"): with ``per_value`` each state value gets its own N(0, std) draw (two
joints that share a body see the same noisy xyz); with ``shared_offset`` one N(0, std) xyz offset
per sample is added to every xyz of that sample (push: both boxes get the same offset).

Labels of the graph models are in ``body.joint_nodes()`` order (joint j = graph node j); the MLP
uses node slots (slot s = the joint of node ``s + 1``: no root has a joint, an arm's base
included), so an MLP output unit always means the same limb.

Precision: ``fp32`` or ``bf16``. bf16 keeps fp32 master weights and Adam state; the forward casts
weights and activations to bfloat16 explicitly (AMX/avx512-bf16 matmuls through oneDNN) and the
logits back to fp32 for the loss. docs/benchmarks.md ("Classifier training (CPU)") has the
timings and the fitness-ranking agreement with fp32 that justify it as the default on CPUs with
native bf16.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from .morphology import Morphology, feature_dim, flat_dim, flat_features, joint_bodies, line_graph
from .scenarios import Scenario, max_joints

NUM_CLASSES = 4
IGNORE_INDEX = -100
STATE_DIM = 6  # per joint: two xyz
BUFFER_VERSION = 1
MODELS = ("auto", "gnn", "mlp")
AGGRS = ("add", "mean")  # PyG's names: "add" sums over incoming edges
PRECISIONS = ("auto", "fp32", "bf16")


# ---- sizes ---------------------------------------------------------------------------------
def state_slots(sc: Scenario) -> int:
    """Kmax: rows of a stored final state (every limb, or the two boxes)."""
    return sc.morphology.max_nodes if sc.rollout.state == "bodies" else 2


def resolve_model_kind(sc: Scenario, model: str = "auto") -> str:
    if model not in MODELS:
        raise ValueError(f"model: {model!r} is not one of {', '.join(MODELS)}")
    if model == "auto":
        return "mlp" if sc.morphology.fixed_structure else "gnn"
    return model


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


# ---- config --------------------------------------------------------------------------------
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
    def from_dict(cls, data: dict[str, Any] | None) -> "ClassifierConfig":
        data = dict(data or {})
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"classifier.{unknown[0]}: unknown key; allowed: {', '.join(sorted(names))}")
        cfg = cls(**data)
        cfg.validate()
        return cfg

    def validate(self) -> "ClassifierConfig":
        if self.model not in MODELS:
            raise ValueError(f"classifier.model: {self.model!r} is not one of {', '.join(MODELS)}")
        if self.aggr not in AGGRS:
            raise ValueError(f"classifier.aggr: {self.aggr!r} is not one of {', '.join(AGGRS)}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"classifier.precision: {self.precision!r} is not one of {', '.join(PRECISIONS)}")
        for key in ("hidden", "layers", "batch_size", "eval_batch_size"):
            if int(getattr(self, key)) < 1:
                raise ValueError(f"classifier.{key}: must be >= 1, got {getattr(self, key)}")
        if not self.lr > 0:
            raise ValueError(f"classifier.lr: must be > 0, got {self.lr}")
        return self


# ---- buffer --------------------------------------------------------------------------------
_BODY_FIELDS = ("body_ids", "num_joints", "num_nodes", "node_feats", "node_mask", "adj", "joint_src", "flat",
                "sample_start", "sample_count")
_SAMPLE_FIELDS = ("sample_body", "states", "labels", "valid")


class ClassifierBuffer:
    """Every (body, episode) sample ever collected, as pre-collated padded tensors.

    Body tensors (B = bodies): ``body_ids (B,)``, ``num_joints (B,)``, ``num_nodes (B,)``,
    ``node_feats (B, Jmax, F)`` (gnn) or ``flat (B, flat_dim)`` (mlp), ``node_mask (B, Jmax)``,
    ``adj (B, Jmax, Jmax)`` edge counts (``adj[b, i, j]`` = edges j -> i, duplicates accumulated), ``joint_src (B, Jmax, 2)``
    rows of the padded state (index Kmax is a constant zero row: the world / padding).
    Sample tensors (N = samples): ``sample_body (N,)``, ``states (N, Kmax, 3)``,
    ``labels (N, Jmax)`` (-100 = no label), ``valid (N,)``.
    Invalid episodes are stored but never trained on or scored.
    """

    def __init__(self, sc: Scenario, model: str = "auto", device: torch.device | str = "cpu"):
        self.sc = sc
        self.kind = resolve_model_kind(sc, model)
        self.jmax = max_joints(sc)
        self.kmax = state_slots(sc)
        self.device = torch.device(device)
        self.feat_dim = feature_dim(sc) if self.kind == "gnn" else 0
        self.flat_dim = flat_dim(sc) if self.kind == "mlp" else 0
        self.n_bodies = 0
        self.n_samples = 0
        self._t: dict[str, torch.Tensor] = {}
        self._index: dict[int, int] = {}
        self._alloc(16, 512)

    # ---- storage -----------------------------------------------------------------------
    def _shapes(self) -> dict[str, tuple[tuple[int, ...], torch.dtype, float]]:
        J, K = self.jmax, self.kmax
        return {
            "body_ids": ((), torch.int64, 0),
            "num_joints": ((), torch.int64, 0),
            "num_nodes": ((), torch.int64, 0),
            "node_feats": ((J, self.feat_dim), torch.float32, 0),
            "node_mask": ((J,), torch.bool, 0),
            "adj": ((J, J), torch.float32, 0),
            "joint_src": ((J, 2), torch.int64, K),
            "flat": ((self.flat_dim,), torch.float32, 0),
            "sample_start": ((), torch.int64, 0),
            "sample_count": ((), torch.int64, 0),
            "sample_body": ((), torch.int64, 0),
            "states": ((K, 3), torch.float32, 0),
            "labels": ((J,), torch.int64, IGNORE_INDEX),
            "valid": ((), torch.bool, 0),
        }

    def _alloc(self, bodies: int, samples: int) -> None:
        shapes = self._shapes()
        for name, (shape, dtype, fill) in shapes.items():
            rows = bodies if name in _BODY_FIELDS else samples
            new = torch.full((rows, *shape), fill, dtype=dtype, device=self.device)
            old = self._t.get(name)
            if old is not None:
                n = self.n_bodies if name in _BODY_FIELDS else self.n_samples
                new[:n] = old[:n]
            self._t[name] = new

    def _ensure(self, bodies: int, samples: int) -> None:
        cap_b = self._t["body_ids"].shape[0]
        cap_s = self._t["valid"].shape[0]
        if bodies > cap_b or samples > cap_s:
            self._alloc(max(bodies, 2 * cap_b), max(samples, 2 * cap_s))

    def __getattr__(self, name: str) -> torch.Tensor:
        t = self.__dict__.get("_t")
        if t is not None and name in t:
            n = self.n_bodies if name in _BODY_FIELDS else self.n_samples
            return t[name][:n]
        raise AttributeError(name)

    def __len__(self) -> int:
        return self.n_bodies

    # ---- adding ------------------------------------------------------------------------
    def add_body(self, body_id: int, body: Morphology, sc: Scenario | None, labels, states, valid) -> int:
        """Append one body and its episodes; returns its buffer index.

        labels (E, J) int in [0, 4), joints in ``body.joint_nodes()`` order; states (E, K, 3) with
        K = num_nodes (node order) or 2 (boxes); valid (E,) bool.
        """
        sc = self.sc if sc is None else sc
        body_id = int(body_id)
        if body_id in self._index:
            raise ValueError(f"body_id {body_id} is already in the buffer")
        labels = np.asarray(labels)
        states = np.asarray(states, dtype=np.float32)
        valid = np.asarray(valid, dtype=bool).reshape(-1)
        J, N = body.num_joints, body.num_nodes
        E = valid.shape[0]
        K = N if sc.rollout.state == "bodies" else 2
        if J < 1 or J > self.jmax:
            raise ValueError(f"body {body_id}: {J} actuated joints, need 1..{self.jmax} (Jmax of {sc.name})")
        if N > sc.morphology.max_nodes:
            raise ValueError(f"body {body_id}: {N} nodes > max_nodes {sc.morphology.max_nodes}")
        if labels.shape != (E, J):
            raise ValueError(f"body {body_id}: labels shape {labels.shape}, expected {(E, J)}")
        if states.shape != (E, K, 3):
            raise ValueError(f"body {body_id}: states shape {states.shape}, expected {(E, K, 3)}")
        if E and (labels.min() < 0 or labels.max() >= NUM_CLASSES):
            raise ValueError(f"body {body_id}: labels must be in [0, {NUM_CLASSES})")
        if valid.any() and not np.isfinite(states[valid]).all():
            raise ValueError(f"body {body_id}: non-finite state in an episode marked valid")
        states = np.where(valid[:, None, None], states, 0.0).astype(np.float32)

        b, s0 = self.n_bodies, self.n_samples
        self._ensure(b + 1, s0 + E)
        t = self._t
        t["body_ids"][b] = body_id
        t["num_joints"][b] = J
        t["num_nodes"][b] = N
        t["node_mask"][b, :J] = True
        jb = joint_bodies(body)
        if self.kind == "gnn":
            feats, edge_index = line_graph(body, sc)
            if feats.shape != (J, self.feat_dim):
                raise ValueError(f"body {body_id}: line graph features {feats.shape}, expected {(J, self.feat_dim)}")
            t["node_feats"][b, :J] = torch.from_numpy(feats)
            adj = torch.zeros(self.jmax, self.jmax)
            if edge_index.size:
                ei = torch.from_numpy(np.asarray(edge_index, dtype=np.int64))
                adj.index_put_((ei[1], ei[0]), torch.ones(ei.shape[1]), accumulate=True)
            t["adj"][b] = adj
        else:
            t["flat"][b] = torch.from_numpy(flat_features(body, sc))
        src = np.full((self.jmax, 2), self.kmax, dtype=np.int64)
        if sc.rollout.state == "bodies":
            src[:J] = np.where(jb < 0, self.kmax, jb)
        else:
            src[:J] = (0, 1)
        t["joint_src"][b] = torch.from_numpy(src)
        t["sample_start"][b] = s0
        t["sample_count"][b] = E
        sl = slice(s0, s0 + E)
        t["sample_body"][sl] = b
        t["states"][sl] = 0.0
        t["states"][sl, :K] = torch.from_numpy(states)
        lab = torch.full((E, self.jmax), IGNORE_INDEX, dtype=torch.int64)
        if self.kind == "gnn":
            lab[:, :J] = torch.from_numpy(labels.astype(np.int64))
        else:
            slots = torch.as_tensor(body.joint_nodes(), dtype=torch.int64) - 1
            lab[:, slots] = torch.from_numpy(labels.astype(np.int64))
        t["labels"][sl] = lab
        t["valid"][sl] = torch.from_numpy(valid)
        self.n_bodies += 1
        self.n_samples += E
        self._index[body_id] = b
        return b

    def add_rollouts(self, body_ids, bodies, rollouts) -> None:
        """Append every body of a `rollout.Rollouts` (labels/states/valid lists in body order)."""
        for i, (bid, body) in enumerate(zip(body_ids, bodies)):
            self.add_body(bid, body, self.sc, rollouts.labels[i], rollouts.states[i], rollouts.valid[i])

    # ---- queries -----------------------------------------------------------------------
    def index_of(self, body_id: int) -> int:
        return self._index[int(body_id)]

    def valid_indices(self) -> torch.Tensor:
        """Sample indices of every valid episode (the training / scoring set)."""
        return torch.nonzero(self.valid, as_tuple=False).reshape(-1)

    @property
    def n_valid(self) -> int:
        return int(self.valid.sum())

    def input_dim(self) -> int:
        if self.kind == "gnn":
            return self.feat_dim + STATE_DIM
        return self.flat_dim + 3 * self.kmax

    def to(self, device: torch.device | str) -> "ClassifierBuffer":
        """Move the stored tensors to a device (e.g. CUDA for a GPU-resident training loop)."""
        self.device = torch.device(device)
        self._t = {k: v.to(self.device) for k, v in self._t.items()}
        return self

    # ---- batches -----------------------------------------------------------------------
    def noisy_states(self, idx: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        """(len(idx), Kmax + 1, 3) states of the samples with fresh noise; row Kmax = zeros (world)."""
        st = self._t["states"].index_select(0, idx)
        std = float(self.sc.rollout.state_noise)
        if std > 0:
            if self.sc.rollout.state_noise_mode == "per_value":
                noise = torch.randn(st.shape, generator=generator, device=st.device, dtype=st.dtype)
            else:  # shared_offset: one xyz per sample
                noise = torch.randn((st.shape[0], 1, 3), generator=generator, device=st.device, dtype=st.dtype)
            st = st + noise.mul_(std)
        return torch.cat([st, st.new_zeros(st.shape[0], 1, 3)], dim=1)

    def batch(self, idx: torch.Tensor, generator: torch.Generator | None = None
              ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor, torch.Tensor]:
        """(x, adj, labels, body) of the samples `idx`, state noise drawn from `generator`.

        gnn: x (n, Jmax, F + 6), adj (n, Jmax, Jmax). mlp: x (n, flat_dim + 3 Kmax), adj None.
        labels (n, Jmax) with -100 where there is no joint; body (n,) buffer body indices.
        """
        t = self._t
        body = t["sample_body"].index_select(0, idx)
        st = self.noisy_states(idx, generator)  # (n, K + 1, 3)
        labels = t["labels"].index_select(0, idx)
        if self.kind == "mlp":
            k_real = t["num_nodes"].index_select(0, body) if self.sc.rollout.state == "bodies" else None
            st = st[:, : self.kmax]
            if k_real is not None:  # slots past the body's limbs stay exactly zero (no noise)
                rows = torch.arange(self.kmax, device=st.device)
                st = st * (rows[None, :] < k_real[:, None]).unsqueeze(-1).to(st.dtype)
            x = torch.cat([t["flat"].index_select(0, body), st.reshape(st.shape[0], -1)], dim=1)
            return x, None, labels, body
        src = t["joint_src"].index_select(0, body)  # (n, J, 2)
        n = idx.shape[0]
        gathered = torch.gather(st, 1, src.reshape(n, -1, 1).expand(-1, -1, 3))  # (n, 2J, 3)
        x = torch.cat([t["node_feats"].index_select(0, body), gathered.reshape(n, self.jmax, STATE_DIM)], dim=2)
        adj = t["adj"].index_select(0, body)
        return x, adj, labels, body

    # ---- persistence -------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "version": BUFFER_VERSION,
            "scenario": self.sc.name,
            "kind": self.kind,
            "jmax": self.jmax,
            "kmax": self.kmax,
            "feat_dim": self.feat_dim,
            "flat_dim": self.flat_dim,
        }
        for name in self._t:
            out[name] = getattr(self, name).detach().cpu().clone()
        return out

    def save(self, path) -> None:
        torch.save(self.state_dict(), path)

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], sc: Scenario, device: torch.device | str = "cpu") -> "ClassifierBuffer":
        if state.get("version") != BUFFER_VERSION:
            raise ValueError(f"buffer version {state.get('version')!r}, expected {BUFFER_VERSION}")
        buf = cls(sc, state["kind"], device=device)
        for key in ("scenario", "jmax", "kmax", "feat_dim", "flat_dim"):
            mine = sc.name if key == "scenario" else getattr(buf, key)
            if state[key] != mine:
                raise ValueError(f"buffer {key} = {state[key]!r} does not match the scenario ({mine!r})")
        nb = int(state["body_ids"].shape[0])
        ns = int(state["valid"].shape[0])
        buf._alloc(max(nb, 16), max(ns, 512))
        for name in buf._t:
            buf._t[name][: state[name].shape[0]] = state[name].to(buf.device)
        buf.n_bodies, buf.n_samples = nb, ns
        buf._index = {int(b): i for i, b in enumerate(state["body_ids"].tolist())}
        return buf

    @classmethod
    def load(cls, path, sc: Scenario, device: torch.device | str = "cpu") -> "ClassifierBuffer":
        return cls.from_state_dict(torch.load(path, map_location="cpu", weights_only=True), sc, device)


# ---- models --------------------------------------------------------------------------------
class DenseGraphConv(nn.Module):
    """torch_geometric.nn.GraphConv on a dense padded batch.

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

    def forward(self, x: torch.Tensor, adj: torch.Tensor, fused: bool = True, dtype: torch.dtype | None = None) -> torch.Tensor:
        w_root, w_rel, b = self.lin_root.weight, self.lin_rel.weight, self.lin_rel.bias
        if fused and w_rel.shape[1] >= w_rel.shape[0]:
            # square/narrowing layers: aggregate after transforming, A (x W_rel^T) = (A x) W_rel^T
            # (linearity; only rounding differs), which skips the [x, Ax] concatenation and its
            # backward: 3.9 vs 5.2 ms per 128-graph batch (bf16, 2 threads, this CPU)
            if dtype is not None:
                w_root, w_rel, b = w_root.to(dtype), w_rel.to(dtype), b.to(dtype)
            return F.linear(x, w_root, b) + torch.bmm(adj, F.linear(x, w_rel))
        agg = torch.bmm(adj, x)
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

    def __init__(self, in_dim: int, hidden: int = 192, layers: int = 3, aggr: str = "add",
                 precision: str = "fp32", fused: bool = True):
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
            c.reset_parameters()
        self.head.reset_parameters()

    def forward(self, x: torch.Tensor, adj: torch.Tensor) -> torch.Tensor:
        """x (n, J, in_dim), adj (n, J, J) edge counts -> logits (n, J, 4) float32.

        ``add``: adj is used as is (a doubled edge weighs 2); ``mean``: rows divided by their
        edge count, so doubling every edge changes nothing."""
        if self.aggr == "mean":
            adj = adj / adj.sum(dim=-1, keepdim=True).clamp_min(1.0)
        dtype = _dtype_of(self.precision)
        h = x if dtype is None else x.to(dtype)
        a = adj if dtype is None else adj.to(dtype)
        for conv in self.convs:
            h = F.relu(conv(h, a, self.fused, dtype))
        w, b = self.head.weight, self.head.bias
        if dtype is not None:
            w, b = w.to(dtype), b.to(dtype)
        return F.linear(h, w, b).float()

    def to_pyg(self) -> nn.Module:
        """A torch_geometric model (GraphConv layers) with these weights, fp32, for checks."""
        return _PygGraphClassifier(self)


class _PygGraphClassifier(nn.Module):
    def __init__(self, dense: GraphClassifier):
        super().__init__()
        from torch_geometric.nn import GraphConv

        self.convs = nn.ModuleList()
        for c in dense.convs:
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


def make_model(buffer_or_sc: "ClassifierBuffer | Scenario", cfg: ClassifierConfig | None = None,
               seed: int | None = None, device: torch.device | str = "cpu") -> nn.Module:
    """A fresh q_phi for a scenario (the re-initialisation every N generations is a new model)."""
    cfg = (cfg or ClassifierConfig()).validate()
    if isinstance(buffer_or_sc, ClassifierBuffer):
        sc, kind = buffer_or_sc.sc, buffer_or_sc.kind
    else:
        sc, kind = buffer_or_sc, resolve_model_kind(buffer_or_sc, cfg.model)
    precision = resolve_precision(cfg.precision, device)
    if seed is not None:
        torch.manual_seed(seed)
    if kind == "gnn":
        model = GraphClassifier(feature_dim(sc) + STATE_DIM, cfg.hidden, cfg.layers, cfg.aggr, precision, cfg.fused)
    else:
        model = MLPClassifier(flat_dim(sc) + 3 * state_slots(sc), max_joints(sc), cfg.hidden, cfg.layers, precision)
    model.cfg = cfg
    return model.to(device)


def reset(model: nn.Module, seed: int | None = None) -> nn.Module:
    """Re-initialise the weights in place and drop the optimizer state (a fresh q_phi)."""
    if seed is not None:
        torch.manual_seed(seed)
    model.reset_parameters()
    model.__dict__.pop("_tame_opt", None)
    model.__dict__.pop("_tame_graph", None)
    return model


# ---- training ------------------------------------------------------------------------------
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


def as_generator(gen: torch.Generator | np.random.Generator | int | None, device: torch.device | str = "cpu") -> torch.Generator:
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


def optimizer(model: nn.Module, lr: float = 1e-3) -> torch.optim.Optimizer:
    """The model's Adam, created on first use and kept across `train` calls until `reset` (a
    new `make_model` is a new optimizer too). Its state_dict goes into checkpoints."""
    return _optimizer(model, lr)


def _optimizer(model: nn.Module, lr: float) -> torch.optim.Optimizer:
    opt = model.__dict__.get("_tame_opt")
    if opt is None or opt.param_groups[0]["lr"] != lr:
        dev = next(model.parameters()).device.type
        fused = dev in ("cpu", "cuda")
        # capturable: Adam's step counter lives on the device, so a CUDA graph can replay it
        opt = torch.optim.Adam(model.parameters(), lr=lr, fused=fused, capturable=_graphed(model))
        model.__dict__["_tame_opt"] = opt
    return opt


def _graphed(model: nn.Module) -> bool:
    cfg = getattr(model, "cfg", None)
    return bool(cfg is not None and cfg.cuda_graphs and next(model.parameters()).device.type == "cuda")


class _GraphedStep:
    """One training step captured as a CUDA graph: gather the batch `idx` from the buffer, draw
    its state noise (the default CUDA generator, which graphs replay with fresh numbers), forward,
    cross entropy, backward, Adam; the loss / correct / count sums accumulate on the device.
    Valid while the buffer's storage and the optimizer stay the same (`key`)."""

    def __init__(self, model: nn.Module, buffer: "ClassifierBuffer", opt: torch.optim.Optimizer, batch_size: int):
        dev = next(model.parameters()).device
        self.idx = torch.zeros(batch_size, dtype=torch.int64, device=dev)
        self.keep = torch.ones(batch_size, dtype=torch.bool, device=dev)
        self.sums = torch.zeros(3, dtype=torch.float64, device=dev)  # loss * count, correct, count
        self.idx.copy_(buffer.valid_indices()[:1].expand(batch_size))
        # warm-up steps on a side stream (CUDA graphs need it), then every parameter and Adam
        # state is put back: warm-up must not train
        saved = [p.detach().clone() for p in model.parameters()]
        saved_state = {k: {n: (v.clone() if torch.is_tensor(v) else v) for n, v in st.items()}
                       for k, st in opt.state.items()}
        side = torch.cuda.Stream(device=dev)
        side.wait_stream(torch.cuda.current_stream(dev))
        with torch.cuda.stream(side):
            for _ in range(3):
                opt.zero_grad(set_to_none=True)
                self._body(model, buffer, opt)
        torch.cuda.current_stream(dev).wait_stream(side)
        opt.zero_grad(set_to_none=True)
        self.graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(self.graph):
            self._body(model, buffer, opt)
        with torch.no_grad():
            for p, v in zip(model.parameters(), saved):
                p.copy_(v)
            for k, st in opt.state.items():
                old = saved_state.get(k)
                for n, v in st.items():
                    if torch.is_tensor(v):
                        v.copy_(old[n]) if old is not None else v.zero_()
        self.sums.zero_()
        self.key = _graph_key(buffer, opt, batch_size, model)

    def _body(self, model, buffer, opt) -> None:
        x, adj, labels, _ = buffer.batch(self.idx, None)
        labels = torch.where(self.keep[:, None], labels, torch.full_like(labels, IGNORE_INDEX))
        logits = model(x, adj)
        flat = labels.reshape(-1)
        loss = F.cross_entropy(logits.reshape(-1, NUM_CLASSES), flat, ignore_index=IGNORE_INDEX)
        loss.backward()
        opt.step()
        with torch.no_grad():
            mask = flat != IGNORE_INDEX
            cnt = mask.sum().double()
            right = ((logits.detach().reshape(-1, NUM_CLASSES).argmax(-1) == flat) & mask).sum().double()
            self.sums += torch.stack([loss.detach().double() * cnt, right, cnt])

    def run(self, idx: torch.Tensor, pad: int) -> None:
        self.idx.copy_(idx)
        if pad:
            self.keep[: idx.shape[0] - pad].fill_(True)
            self.keep[idx.shape[0] - pad:].fill_(False)
        elif not getattr(self, "_all_kept", False):
            self.keep.fill_(True)
        self._all_kept = not pad
        self.graph.replay()


def _graph_key(buffer: "ClassifierBuffer", opt, batch_size: int, model: nn.Module) -> tuple:
    """Everything a captured step reads or writes by address: buffer storage, parameters, Adam state."""
    state = [v.data_ptr() for st in opt.state.values() for v in st.values() if torch.is_tensor(v)]
    return (id(buffer), id(opt), batch_size, *(t.data_ptr() for t in buffer._t.values()),
            *(p.data_ptr() for p in model.parameters()), *state)


def _train_graphed(model, buffer, epochs, batch_size, lr, gen) -> tuple[float, float, float, float, float, float, int]:
    opt = _optimizer(model, lr)
    step = model.__dict__.get("_tame_graph")
    if step is None or step.key != _graph_key(buffer, opt, batch_size, model):
        step = _GraphedStep(model, buffer, opt, batch_size)
        model.__dict__["_tame_graph"] = step
    dev = step.idx.device
    # the graph's noise comes from the default CUDA generator: seed it from the caller's
    # (drawn from a copy of its state, so the shuffles stay those of the eager loop)
    state = gen.get_state()
    torch.cuda.manual_seed(int(torch.randint(0, 2**62, (1,), generator=gen, device=gen.device).item()))
    gen.set_state(state)
    valid = buffer.valid_indices().to(dev)
    n = int(valid.shape[0])
    tot = torch.zeros(3, dtype=torch.float64, device=dev)
    ep = tot
    batches = 0
    for _ in range(epochs if n else 0):
        perm = valid[torch.randperm(n, generator=gen, device=dev)]
        step.sums.zero_()
        for lo in range(0, n, batch_size):
            idx = perm[lo: lo + batch_size]
            pad = batch_size - idx.shape[0]
            if pad:
                idx = torch.cat([idx, idx[:1].expand(pad)])
            step.run(idx, pad)
            batches += 1
        ep = step.sums.clone()
        tot += ep
    tot, ep = tot.tolist(), ep.tolist()
    return tot[0], tot[1], tot[2], ep[0], ep[1], ep[2], batches


def _runner(model: nn.Module, device: torch.device):
    """The callable that runs the forward: the model itself, or a compiled one (cached)."""
    cfg = getattr(model, "cfg", None)
    if cfg is None:
        return model
    if cfg.compile:
        key, mode = "_tame_compiled", "default"
    else:
        return model
    fn = model.__dict__.get(key)
    if fn is None:
        fn = torch.compile(model, mode=mode, dynamic=False)
        model.__dict__[key] = fn
    return fn


def train(model: nn.Module, buffer: ClassifierBuffer, epochs: int, batch_size: int = 128, lr: float = 1e-3,
          generator: torch.Generator | np.random.Generator | int | None = None) -> TrainStats:
    """Train q_phi on all valid samples: Adam, shuffled minibatches, fresh state noise per batch.

    Every batch has exactly `batch_size` samples: the last one of an epoch is padded with
    repeats whose labels are all -100, which changes nothing (the loss is the mean over labelled
    joints) but keeps shapes fixed (compile / CUDA graphs). Adam state persists across calls on
    the same model until `reset(model)`.
    """
    device = next(model.parameters()).device
    cfg = getattr(model, "cfg", None)
    if cfg is not None and cfg.threads:
        torch.set_num_threads(int(cfg.threads))
    gen = as_generator(generator, device)
    if _graphed(model):
        model.train()
        t0 = time.perf_counter()
        n = buffer.n_valid
        loss_sum, right, count, ep_loss, ep_right, ep_count, batches = _train_graphed(
            model, buffer, epochs, batch_size, lr, gen)
        secs = time.perf_counter() - t0
        c = max(count, 1.0)
        stats = TrainStats(loss=loss_sum / c if batches else float("nan"), accuracy=right / c if batches else float("nan"),
                           seconds=secs, samples_per_s=(n * epochs / secs) if secs > 0 and n else 0.0, epochs=epochs,
                           batches=batches, samples=n)
        if ep_count > 0:
            stats.last_epoch_loss, stats.last_epoch_accuracy = ep_loss / ep_count, ep_right / ep_count
        return stats
    opt = _optimizer(model, lr)
    fwd = _runner(model, device)
    valid = buffer.valid_indices().to(device)
    n = int(valid.shape[0])
    model.train()
    t0 = time.perf_counter()
    tot_loss = torch.zeros((), dtype=torch.float64, device=device)
    tot_correct = torch.zeros((), dtype=torch.float64, device=device)
    tot_count = torch.zeros((), dtype=torch.float64, device=device)
    ep_loss = ep_correct = ep_count = None
    batches = 0
    for _ in range(epochs if n else 0):
        perm = valid[torch.randperm(n, generator=gen, device=device)]
        ep_loss = torch.zeros_like(tot_loss)
        ep_correct = torch.zeros_like(tot_loss)
        ep_count = torch.zeros_like(tot_loss)
        for lo in range(0, n, batch_size):
            idx = perm[lo : lo + batch_size]
            pad = batch_size - idx.shape[0]
            if pad:
                idx = torch.cat([idx, idx[:1].expand(pad)])
            x, adj, labels, _ = buffer.batch(idx, gen)
            if pad:
                labels = labels.clone()
                labels[-pad:] = IGNORE_INDEX
            logits = fwd(x, adj)
            flat_labels = labels.reshape(-1)
            loss = F.cross_entropy(logits.reshape(-1, NUM_CLASSES), flat_labels, ignore_index=IGNORE_INDEX)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            with torch.no_grad():
                mask = flat_labels != IGNORE_INDEX
                cnt = mask.sum()
                ep_loss += loss.detach().double() * cnt
                ep_correct += ((logits.detach().reshape(-1, NUM_CLASSES).argmax(-1) == flat_labels) & mask).sum()
                ep_count += cnt
            batches += 1
        tot_loss += ep_loss
        tot_correct += ep_correct
        tot_count += ep_count
    secs = time.perf_counter() - t0
    c = max(float(tot_count), 1.0)
    stats = TrainStats(
        loss=float(tot_loss) / c if batches else float("nan"),
        accuracy=float(tot_correct) / c if batches else float("nan"),
        seconds=secs,
        samples_per_s=(n * epochs / secs) if secs > 0 and n else 0.0,
        epochs=epochs,
        batches=batches,
        samples=n,
    )
    if ep_count is not None and float(ep_count) > 0:
        stats.last_epoch_loss = float(ep_loss) / float(ep_count)
        stats.last_epoch_accuracy = float(ep_correct) / float(ep_count)
    return stats


@torch.no_grad()
def predict(model: nn.Module, buffer: ClassifierBuffer, idx: torch.Tensor | None = None, noise_seed: int | None = 0,
            batch_size: int | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-joint cross entropy and correctness of the samples `idx` (default: all valid), with
    fresh state noise drawn from `noise_seed` (an int, a generator, or None for a random seed).
    Batched (``eval_batch_size``), no grad, in the model's precision.

    Returns (ce (n, Jmax) float64 with 0 at unlabelled joints, correct (n, Jmax) bool,
    labelled (n, Jmax) bool, body (n,) buffer body indices).
    """
    device = next(model.parameters()).device
    cfg = getattr(model, "cfg", None)
    batch_size = batch_size or (cfg.eval_batch_size if cfg is not None else 4096)
    idx = buffer.valid_indices() if idx is None else idx
    idx = idx.to(device)
    gen = as_generator(noise_seed, device)
    was_training = model.training
    model.eval()
    ces, cors, labs, bodies = [], [], [], []
    for lo in range(0, int(idx.shape[0]), batch_size):
        x, adj, labels, body = buffer.batch(idx[lo : lo + batch_size], gen)
        logits = model(x, adj)
        ce = F.cross_entropy(logits.reshape(-1, NUM_CLASSES), labels.reshape(-1), ignore_index=IGNORE_INDEX,
                             reduction="none").reshape(labels.shape)
        ces.append(ce.double())
        labelled = labels != IGNORE_INDEX
        cors.append((logits.argmax(-1) == labels) & labelled)
        labs.append(labelled)
        bodies.append(body)
    model.train(was_training)
    if not ces:
        j = buffer.jmax
        none = torch.zeros(0, j, dtype=torch.bool, device=device)
        return none.double(), none, none, torch.zeros(0, dtype=torch.int64, device=device)
    return torch.cat(ces), torch.cat(cors), torch.cat(labs), torch.cat(bodies)


__all__ = [
    "IGNORE_INDEX",
    "NUM_CLASSES",
    "ClassifierBuffer",
    "ClassifierConfig",
    "DenseGraphConv",
    "GraphClassifier",
    "MLPClassifier",
    "TrainStats",
    "as_generator",
    "bf16_supported",
    "make_model",
    "max_joints",
    "optimizer",
    "predict",
    "reset",
    "resolve_precision",
    "state_slots",
    "train",
]
