"""A GraphConv policy and value model for rsl-rl's PPO, over one body's line graph (NGE, SPEC 5).

One graph node per actuated joint (the line graph of `morphology.features.line_graph`, the same
graph TAME's classifier uses). Node k's input is

    [dynamic (normalised) | one-hot task id (raw) | static line-graph features of joint k]

dynamic (``14 + extras`` values): the observation of the joint's parent limb (6: x, y relative to
the root, z, subtree linear velocity; zeros for an arm's root joint, whose parent is the world),
of its child limb (6), the joint's qpos and qvel, and the task's extras (reach: tip - goal;
push: box - goal, box, box - tip), the same for every node. All of it is gathered from
`BodyVecEnv`'s flat observation with the index map of `BodyVecEnv.obs_layout`, so the env is
unchanged. The normaliser is per feature column, shared by every node, so its statistics do not
depend on the body and carry over to a mutated child unchanged.

Network: ``layers`` x GraphConv(``hidden``) + ReLU (`classifier.DenseGraphConv`, tested equal to
PyG's GraphConv), aggregation ``add`` (GraphConv's default sum) over the line graph's doubled edge
list, each neighbour counted twice: the release's NGE-like used PyG's GraphConv on the same
doubled line graph as its classifier (SPEC sections 4, 5 and 8; docs/baselines.md). ``aggr="mean"``
is an option. Then

- actor (``head="node"``): a Linear(hidden, 1) on every node = the mean action of that joint,
  with rsl-rl's `GaussianDistribution` (one std per joint: the only per-joint parameter);
- critic (``head="pool"``): the mean of the node embeddings, Linear(hidden, 1).

The weights are shared by all nodes, so they transfer to any body of the scenario;
`inherit_state` maps the per-joint std from a parent to a mutated child by node identity
(`morphology.mutation.mutate_tracked`).

rsl-rl builds the models itself (``PPO.construct_algorithm``: ``resolve_class(cfg["actor"])``,
then ``cls(obs, obs_groups, "actor", num_actions, **cfg)``); `rsl_cfg` writes that config with
the body's graph in it.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.models import MLPModel
from rsl_rl.modules import EmpiricalNormalization
from rsl_rl.utils import resolve_class

from ..classifier import DenseGraphConv
from ..morphology import Morphology, adjacency, line_graph
from ..scenarios import Scenario

CLASS_NAME = "tame_warp.evolve.graph_policy:GraphPolicyModel"
LIMB_OBS = 6  # per limb: x, y relative to the root, z, subtree linear velocity
DYNAMIC_BASE = 2 * LIMB_OBS + 2  # parent limb, child limb, qpos, qvel


def graph_spec(body: Morphology, sc: Scenario, layout: dict) -> dict:
    """The body's graph for `GraphPolicyModel`: plain lists (rsl-rl deep-copies its config).

    layout: `BodyVecEnv.obs_layout()`. Graph node k is the env's action k (actuated joint
    ``layout["joint_nodes"][k]``), so the actor's outputs are in the env's action order.
    """
    feats, edges = line_graph(body, sc)
    order = body.joint_nodes()  # line-graph row order
    env_nodes = [int(n) for n in layout["joint_nodes"]]
    if sorted(env_nodes) != sorted(order):
        raise ValueError(f"obs layout joints {env_nodes} are not the body's actuated joints {order}")
    row = {n: i for i, n in enumerate(order)}
    perm = [row[n] for n in env_nodes]  # env joint k = line-graph row perm[k]
    J = len(env_nodes)
    adj = adjacency(edges, J)[np.ix_(perm, perm)]  # in the env's joint order
    l0, n_limbs, lw = layout["limb"]
    j0, n_joints, jw = layout["joint"]
    e0, ne = layout["extra"]
    h0, nh = layout["onehot"]
    zero = int(layout["obs_dim"])  # index of an appended zero column
    gather = []
    for k, node in enumerate(env_nodes):
        parent = body.nodes[node].parent
        cols = [l0 + parent * lw + c for c in range(LIMB_OBS)] if parent >= 0 else [zero] * LIMB_OBS
        cols += [l0 + node * lw + c for c in range(LIMB_OBS)]
        cols += [j0 + k * jw, j0 + k * jw + 1]
        cols += list(range(e0, e0 + ne))
        gather.append(cols)
    return {
        "joint_nodes": env_nodes,
        "static": feats[perm].tolist(),
        "adj": adj.tolist(),
        "gather": gather,
        "onehot": list(range(h0, h0 + nh)),
        "obs_dim": zero,
    }


def dynamic_dim(graph: dict) -> int:
    return len(graph["gather"][0])


class GraphPolicyModel(MLPModel):
    """rsl-rl model (the `MLPModel` interface, non-recurrent) running a GraphConv stack on one
    body's line graph; see the module docstring. `graph` comes from `graph_spec`."""

    is_recurrent = False

    def __init__(
        self,
        obs,
        obs_groups,
        obs_set: str,
        output_dim: int,
        graph: dict,
        hidden: int = 192,
        layers: int = 3,
        aggr: str = "add",
        head: str = "node",
        obs_normalization: bool = True,
        distribution_cfg: dict | None = None,
    ) -> None:
        nn.Module.__init__(self)
        self.obs_groups, self.obs_dim = self._get_obs_dim(obs, obs_groups, obs_set)
        if self.obs_dim != graph["obs_dim"]:
            raise ValueError(f"graph: built for observations of {graph['obs_dim']} values, got {self.obs_dim}")
        if head not in ("node", "pool"):
            raise ValueError(f"head: {head!r} is not node or pool")
        J = len(graph["joint_nodes"])
        if head == "node" and output_dim != J:
            raise ValueError(f"a per-joint head outputs one value per joint ({J}), not {output_dim}")
        if aggr not in ("add", "mean"):
            raise ValueError(f"aggr: {aggr!r} is not add or mean")
        adj = torch.tensor(graph["adj"], dtype=torch.float32).reshape(J, J)
        if aggr == "mean":
            adj = adj / adj.sum(dim=-1, keepdim=True).clamp_min(1.0)
        # body-specific, rebuilt from the graph: not in the state dict, so weights move between bodies
        self.register_buffer("adj", adj, persistent=False)
        self.register_buffer(
            "static", torch.tensor(graph["static"], dtype=torch.float32).reshape(J, -1), persistent=False
        )
        self.register_buffer("gather", torch.tensor(graph["gather"], dtype=torch.long).reshape(J, -1), persistent=False)
        self.register_buffer("onehot_cols", torch.tensor(graph["onehot"], dtype=torch.long), persistent=False)
        self.head_kind, self.num_nodes = head, J
        d_dyn = self.gather.shape[1]
        self.obs_normalization = obs_normalization
        self.obs_normalizer: nn.Module = EmpiricalNormalization(d_dyn) if obs_normalization else nn.Identity()
        in_dim = d_dyn + len(graph["onehot"]) + self.static.shape[1]
        dims = [in_dim] + [hidden] * layers
        self.convs = nn.ModuleList([DenseGraphConv(a, b) for a, b in zip(dims[:-1], dims[1:])])
        self.head = nn.Linear(hidden, 1 if head == "node" else output_dim)
        if distribution_cfg is not None:
            dist_class, dist_cfg = resolve_class(distribution_cfg)
            self.distribution = dist_class(output_dim, **dist_cfg)
            if self.distribution.input_dim != output_dim:
                raise ValueError(
                    "the per-joint head needs a distribution whose input is the mean (GaussianDistribution)"
                )
        else:
            self.distribution = None
        if head == "node":  # small initial means: the std decides the first actions
            nn.init.uniform_(self.head.weight, -1e-3, 1e-3)
            nn.init.zeros_(self.head.bias)

    # ---- features --------------------------------------------------------------------------
    def _flat(self, obs) -> torch.Tensor:
        return torch.cat([obs[g] for g in self.obs_groups], dim=-1)

    def dynamic_features(self, flat: torch.Tensor) -> torch.Tensor:
        """(B, obs_dim) flat observations -> (B, J, dynamic_dim) per-joint dynamic inputs."""
        padded = F.pad(flat, (0, 1))  # the zero column for a missing parent limb
        return padded[:, self.gather]  # (B, J, d_dyn)

    def node_inputs(self, flat: torch.Tensor) -> torch.Tensor:
        """(B, obs_dim) flat observations -> (B, J, in_dim) node inputs."""
        B = flat.shape[0]
        parts = [self.obs_normalizer(self.dynamic_features(flat))]
        if self.onehot_cols.numel():
            parts.append(flat[:, self.onehot_cols].unsqueeze(1).expand(B, self.num_nodes, -1))
        parts.append(self.static.unsqueeze(0).expand(B, -1, -1))
        return torch.cat(parts, dim=-1)

    def embed(self, flat: torch.Tensor) -> torch.Tensor:
        h = self.node_inputs(flat)
        adj = self.adj.unsqueeze(0).expand(h.shape[0], -1, -1)
        for conv in self.convs:
            h = F.relu(conv(h, adj))
        return h

    def get_latent(self, obs, masks=None, hidden_state=None) -> torch.Tensor:
        return self._flat(obs)

    # ---- rsl-rl model interface ------------------------------------------------------------
    def forward(self, obs, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
        h = self.embed(self._flat(obs))
        # the head in fp32 even under PPO's bf16 autocast: the distribution's log-probs stay exact
        with torch.autocast(device_type=h.device.type, enabled=False):
            h = h.float()
            out = self.head(h).squeeze(-1) if self.head_kind == "node" else self.head(h.mean(dim=1))
        if self.distribution is not None:
            if stochastic_output:
                self.distribution.update(out)
                return self.distribution.sample()
            return self.distribution.deterministic_output(out)
        return out

    def update_normalization(self, obs) -> None:
        if isinstance(self.obs_normalizer, EmpiricalNormalization):  # obs_normalization on
            d = self.dynamic_features(self._flat(obs))
            self.obs_normalizer.update(d.reshape(-1, d.shape[-1]))

    def as_jit(self) -> nn.Module:  # pragma: no cover - export is not needed for NGE
        raise NotImplementedError("GraphPolicyModel has no TorchScript export")

    def as_onnx(self, verbose: bool) -> nn.Module:  # pragma: no cover
        raise NotImplementedError("GraphPolicyModel has no ONNX export")


def rsl_cfg(ppo, graph: dict, hidden: int = 192, layers: int = 3, aggr: str = "add") -> dict:
    """rsl-rl's config (`PPOConfig.rsl_cfg` layout) with graph actor and critic for one body."""
    cfg = ppo.rsl_cfg()
    common = {
        "class_name": CLASS_NAME,
        "graph": graph,
        "hidden": hidden,
        "layers": layers,
        "aggr": aggr,
        "obs_normalization": ppo.obs_normalization,
    }
    cfg["actor"] = {
        **common,
        "head": "node",
        "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": ppo.init_std},
    }
    cfg["critic"] = {**common, "head": "pool"}
    return cfg


STD_KEYS = ("distribution.std_param", "distribution.log_std_param")


def inherit_state(
    actor_state: dict, parent_nodes: list[int], child_nodes: list[int], origin: list[int], init_std: float | None = None
) -> dict:
    """The actor state dict for a mutated child: every shared weight copied, the per-joint std
    mapped joint by joint. parent_nodes / child_nodes: the graph's ``joint_nodes`` (action order)
    of parent and child; origin: per child node, the parent node it descends from (-1: new).
    A new joint gets `init_std`, or the mean of the parent's stds when None."""
    out = {k: v.clone() for k, v in actor_state.items()}
    where = {n: k for k, n in enumerate(parent_nodes)}
    for key in STD_KEYS:
        if key not in actor_state:
            continue
        old = actor_state[key]
        log = key.endswith("log_std_param")
        if init_std is None:
            fill = old.mean()
        else:
            fill = torch.tensor(float(np.log(init_std)) if log else float(init_std), dtype=old.dtype)
        new = torch.empty(len(child_nodes), dtype=old.dtype)
        for k, n in enumerate(child_nodes):
            o = origin[n]
            new[k] = old[where[o]] if o >= 0 and o in where else fill
        out[key] = new
    return out


__all__ = ["CLASS_NAME", "GraphPolicyModel", "dynamic_dim", "graph_spec", "inherit_state", "rsl_cfg"]
