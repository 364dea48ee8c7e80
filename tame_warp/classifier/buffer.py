"""Every (body, episode) sample ever collected, as pre-collated padded tensors (SPEC section 4).

Per body (static): the line-graph node features padded to ``Jmax`` joints, a node mask, the dense
adjacency ``(Jmax, Jmax)`` (edge counts, ``adj[i, j]`` = edges j -> i: 2 for a neighbour, since the
line graph lists every edge twice) and, per joint, the rows of the final state to read (parent
body, child body). Per sample: the final state ``(Kmax, 3)``, labels ``(Jmax,)`` with -100 padding,
and the validity flag. Samples point to their body by index, so a body's graph is stored once and
shared by its episodes; a minibatch is a handful of ``index_select`` calls (no per-batch Python
collation).

Per-joint input (SPEC section 4): ``[line-graph node features | state of the joint's two
bodies]``: ``bodies`` state: parent xyz then child xyz, the rows of s_T as the rollout records
them (SPEC section 3), gathered by `morphology.joint_bodies`. A joint whose parent is the world
(a root carrying a joint, which no scenario's bodies have) reads a constant (0, 0, 0), not part
of s_T and without noise; a root without a joint (locomotion, an arm's base capsule, SPEC
section 2) has no row and its children read its s_T row like any other parent. ``boxes`` state
(push): the 6 box coordinates for every joint.

State noise is added to s_T, before it is given to the joints (SPEC: "noise added when the
classifier sees a state"): with ``per_value`` each state value gets its own N(0, std) draw (two
joints that share a body see the same noisy xyz); with ``shared_offset`` one N(0, std) xyz offset
per sample is added to every xyz of that sample (push: both boxes get the same offset).

Labels of the graph models are in ``body.joint_nodes()`` order (joint j = graph node j); the MLP
uses node slots (slot s = the joint of node ``s + 1``: no root has a joint, an arm's base
included), so an MLP output unit always means the same limb.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..morphology import Morphology, adjacency, feature_dim, flat_dim, flat_features, joint_bodies, line_graph
from ..scenarios import Scenario, max_joints
from .config import IGNORE_INDEX, NUM_CLASSES, STATE_DIM, resolve_model_kind

BUFFER_VERSION = 1


def state_slots(sc: Scenario) -> int:
    """Kmax: rows of a stored final state (every limb, or the two boxes)."""
    return sc.morphology.max_nodes if sc.rollout.state == "bodies" else 2


_BODY_FIELDS = (
    "body_ids",
    "num_joints",
    "num_nodes",
    "node_feats",
    "node_mask",
    "adj",
    "joint_src",
    "flat",
    "sample_start",
    "sample_count",
)
_SAMPLE_FIELDS = ("sample_body", "states", "labels", "valid")


@dataclass
class PackedEdges:
    """The line-graph edges of a packed batch: the batch's graphs end to end, only their real
    joints (node p of the packed batch is joint j of row ``sample[p]`` for the p-th True of
    ``mask``). Edge e runs src[e] -> dst[e] with weight[e] = its count (2: the release lists
    every edge twice); edges are sorted by dst (`models.EdgeOperator` builds its CSR rows from
    that order)."""

    src: torch.Tensor  # (E,) int64 packed node
    dst: torch.Tensor  # (E,) int64 packed node
    weight: torch.Tensor  # (E,) float32
    sample: torch.Tensor  # (nodes,) int64 batch row of each packed node
    mask: torch.Tensor  # (n, Jmax) bool: the real joints of each batch row

    @property
    def nodes(self) -> int:
        return int(self.sample.shape[0])


def pack(
    x: torch.Tensor, adj: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, PackedEdges, torch.Tensor]:
    """A padded batch (x (n, J, F), adj (n, J, J) edge counts j -> i, labels (n, J)) -> its real
    joints end to end: (x (nodes, F), edges, labels (nodes,))."""
    n, J = mask.shape
    pos = torch.cumsum(mask.reshape(-1), 0) - 1  # packed index of (row, joint)
    nz = adj.nonzero()  # (E, 3): row, dst joint, src joint
    flat_dst, flat_src = nz[:, 0] * J + nz[:, 1], nz[:, 0] * J + nz[:, 2]
    weight = adj[nz[:, 0], nz[:, 1], nz[:, 2]]
    rows = torch.arange(n, device=mask.device)[:, None].expand(n, J)[mask]
    edges = PackedEdges(pos[flat_src], pos[flat_dst], weight, rows, mask)
    return x[mask], edges, labels[mask]


def unpack(values: torch.Tensor, edges: PackedEdges, fill=0) -> torch.Tensor:
    """Per packed node values (nodes, ...) -> padded (n, Jmax, ...) with `fill` at padding."""
    out = values.new_full((*edges.mask.shape, *values.shape[1:]), fill)
    out[edges.mask] = values
    return out


class ClassifierBuffer:
    """Every (body, episode) sample ever collected, as pre-collated padded tensors.

    Body tensors (B = bodies): ``body_ids (B,)``, ``num_joints (B,)``, ``num_nodes (B,)``,
    ``node_feats (B, Jmax, F)`` (gnn) or ``flat (B, flat_dim)`` (mlp), ``node_mask (B, Jmax)``,
    ``adj (B, Jmax, Jmax)`` edge counts (``adj[b, i, j]`` = edges j -> i, duplicates accumulated), ``joint_src (B, Jmax, 2)``
    rows of the padded state (index Kmax is a constant zero row: the world / padding).
    Sample tensors (N = samples): ``sample_body (N,)``, ``states (N, Kmax, 3)``,
    ``labels (N, Jmax)`` (-100 = no label), ``valid (N,)``. Each name reads the filled rows;
    `storage` holds the same tensors at their whole capacity (what a captured training step
    reads by address, and what grows by doubling).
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
        self.storage: dict[str, torch.Tensor] = {}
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
            old = self.storage.get(name)
            if old is not None:
                n = self.n_bodies if name in _BODY_FIELDS else self.n_samples
                new[:n] = old[:n]
            self.storage[name] = new

    def _ensure(self, bodies: int, samples: int) -> None:
        cap_b = self.storage["body_ids"].shape[0]
        cap_s = self.storage["valid"].shape[0]
        if bodies > cap_b or samples > cap_s:
            self._alloc(max(bodies, 2 * cap_b), max(samples, 2 * cap_s))

    def __getattr__(self, name: str) -> torch.Tensor:
        t = self.__dict__.get("storage")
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
        t = self.storage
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
            t["adj"][b] = torch.from_numpy(adjacency(edge_index, self.jmax))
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

    def to(self, device: torch.device | str) -> ClassifierBuffer:
        """Move the stored tensors to a device (e.g. CUDA for a GPU-resident training loop)."""
        self.device = torch.device(device)
        self.storage = {k: v.to(self.device) for k, v in self.storage.items()}
        return self

    # ---- batches -----------------------------------------------------------------------
    def noisy_states(self, idx: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        """(len(idx), Kmax + 1, 3) states of the samples with fresh noise; row Kmax = zeros (world)."""
        st = self.storage["states"].index_select(0, idx)
        std = float(self.sc.rollout.state_noise)
        if std > 0:
            if self.sc.rollout.state_noise_mode == "per_value":
                noise = torch.randn(st.shape, generator=generator, device=st.device, dtype=st.dtype)
            else:  # shared_offset: one xyz per sample
                noise = torch.randn((st.shape[0], 1, 3), generator=generator, device=st.device, dtype=st.dtype)
            st = st + noise.mul_(std)
        return torch.cat([st, st.new_zeros(st.shape[0], 1, 3)], dim=1)

    def batch(
        self, idx: torch.Tensor, generator: torch.Generator | None = None, packed: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor | PackedEdges | None, torch.Tensor, torch.Tensor]:
        """(x, adj, labels, body) of the samples `idx`, state noise drawn from `generator`.

        gnn: x (n, Jmax, F + 6), adj (n, Jmax, Jmax), labels (n, Jmax) with -100 where there is no
        joint; packed: x (nodes, F + 6), adj a `PackedEdges`, labels (nodes,), the same numbers
        without the padding (the same noise draws). mlp: x (n, flat_dim + 3 Kmax), adj None,
        labels (n, Jmax). body (n,) buffer body indices.
        """
        t = self.storage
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
        dense = t["adj"].index_select(0, body)
        if packed:
            return (*pack(x, dense, labels, t["node_mask"].index_select(0, body)), body)
        return x, dense, labels, body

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
        for name in self.storage:
            out[name] = getattr(self, name).detach().cpu().clone()
        return out

    def save(self, path) -> None:
        torch.save(self.state_dict(), path)

    @classmethod
    def from_state_dict(
        cls, state: dict[str, Any], sc: Scenario, device: torch.device | str = "cpu"
    ) -> ClassifierBuffer:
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
        for name in buf.storage:
            buf.storage[name][: state[name].shape[0]] = state[name].to(buf.device)
        buf.n_bodies, buf.n_samples = nb, ns
        buf._index = {int(b): i for i, b in enumerate(state["body_ids"].tolist())}
        return buf

    @classmethod
    def load(cls, path, sc: Scenario, device: torch.device | str = "cpu") -> ClassifierBuffer:
        return cls.from_state_dict(torch.load(path, map_location="cpu", weights_only=True), sc, device)
