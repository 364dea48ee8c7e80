"""q_phi, its buffer, training and fitness (tame_warp.classifier, tame_warp.fitness).

Fast (CPU, a few seconds each). Data is synthetic on real sampled bodies: the state of every
limb is a function of the label of the joint it hangs on, so the separability is controlled.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from tame_warp.classifier import (
    IGNORE_INDEX,
    ClassifierBuffer,
    ClassifierConfig,
    GraphClassifier,
    Trainer,
    bf16_supported,
    make_model,
    state_slots,
    step_layout,
)
from tame_warp.fitness import LOG_CLASSES, fitness, tame_fitness_formula, variance_fitness
from tame_warp.morphology import Joint, Morphology, Node, joint_bodies, line_graph, sample
from tame_warp.scenarios import load_scenario, max_joints

SC2D = load_scenario("2d")


def _bodies(sc, n, seed=0):
    rng = np.random.default_rng(seed)
    return [sample(sc, rng) for _ in range(n)]


def _signal_states(body, labels, rng, gain=1.0, base_noise=0.0):
    """(E, num_nodes, 3): a limb's x/z = gain * (sign pattern of its joint's label) + noise."""
    E = labels.shape[0]
    st = (
        rng.normal(0.0, base_noise, size=(E, body.num_nodes, 3)).astype(np.float32)
        if base_noise
        else np.zeros((E, body.num_nodes, 3), np.float32)
    )
    for j, node in enumerate(body.joint_nodes()):
        lab = labels[:, j]
        st[:, node, 0] += gain * np.where(lab % 2 == 0, 1.0, -1.0)
        st[:, node, 2] += gain * np.where(lab // 2 == 0, 1.0, -1.0)
    return st


def _buffer(sc, bodies, episodes=16, seed=0, gains=None, invalid=None, model="auto"):
    rng = np.random.default_rng(seed)
    buf = ClassifierBuffer(sc, model)
    for i, b in enumerate(bodies):
        lab = rng.integers(0, 4, size=(episodes, b.num_joints))
        g = 1.0 if gains is None else gains[i]
        if sc.rollout.state == "boxes":
            st = rng.normal(0, 1, size=(episodes, 2, 3)).astype(np.float32)
        else:
            st = _signal_states(b, lab, rng, g, base_noise=0.3)
        valid = np.ones(episodes, bool) if invalid is None else invalid[i]
        buf.add_body(100 + i, b, sc, lab, st, valid)
    return buf


# ---- dense GraphConv == PyG GraphConv ------------------------------------------------------
def _pyg_case(sc, aggr, seed, episodes):
    """Sampled bodies in a buffer, an fp32 GraphClassifier and its PyG twin, the whole padded batch."""
    bodies = _bodies(sc, 12, seed=seed)
    buf = _buffer(sc, bodies, episodes=episodes)
    torch.manual_seed(0)
    model = GraphClassifier(buf.input_dim(), aggr=aggr, precision="fp32")
    idx = torch.arange(buf.n_samples)
    return bodies, buf, model, model.to_pyg(), idx, buf.batch(idx, torch.Generator().manual_seed(0))


@pytest.mark.parametrize("aggr", ["mean", "add"])
@pytest.mark.parametrize("scenario", ["2d", "push"])
def test_dense_graphconv_matches_pyg(aggr, scenario):
    sc = load_scenario(scenario)
    bodies, buf, model, pyg, idx, (x, adj, labels, body) = _pyg_case(sc, aggr, seed=3, episodes=2)
    dense = model(x, adj)
    has_edges = False
    for s in range(buf.n_samples):
        b = bodies[int(body[s])]
        J = b.num_joints
        _, ei = line_graph(b, sc)
        has_edges |= ei.shape[1] > 0
        ref = pyg(x[s, :J], torch.from_numpy(ei))
        torch.testing.assert_close(dense[s, :J], ref, rtol=1e-5, atol=1e-5)
    assert has_edges
    # the aggregations really differ (so the test would catch a wrong `aggr`)
    other = GraphClassifier(buf.input_dim(), aggr="add" if aggr == "mean" else "mean", precision="fp32")
    other.load_state_dict(model.state_dict())
    assert not torch.allclose(other(x, adj), dense, atol=1e-3)


@pytest.mark.parametrize("aggr", ["mean", "add"])
def test_packed_graphs_match_pyg_and_the_padded_forward(aggr):
    """Packed (only real joints, GraphConv as an index_add over the batch's edges) computes what
    PyG's GraphConv computes graph by graph, and what the padded batch computes at its real joints."""
    bodies, buf, model, pyg, idx, (x, adj, labels, body) = _pyg_case(SC2D, aggr, seed=4, episodes=3)
    xp, edges, labels_p, body_p = buf.batch(idx, torch.Generator().manual_seed(0), packed=True)
    assert torch.equal(body, body_p) and edges.nodes == int(buf.num_joints[body].sum()) == xp.shape[0]
    assert torch.equal(labels_p, labels[edges.mask]) and torch.equal(xp, x[edges.mask])  # same noise draws
    packed = model(xp, edges)
    torch.testing.assert_close(packed, model(x, adj)[edges.mask], rtol=1e-5, atol=1e-5)
    start = 0
    for s in range(buf.n_samples):
        b = bodies[int(body[s])]
        J = b.num_joints
        ref = pyg(x[s, :J], torch.from_numpy(line_graph(b, SC2D)[1]))
        torch.testing.assert_close(packed[start : start + J], ref, rtol=1e-5, atol=1e-5)
        start += J


@pytest.mark.parametrize("aggr", ["add", "mean"])
def test_sparse_aggregation_equals_the_index_path(aggr, monkeypatch):
    """The CSR product (fp32) and the index_add path (bf16's) give the same logits and the same
    gradients; a 1-joint body (a node with no edges) included."""
    from tame_warp.classifier import models as M

    bodies = _bodies(SC2D, 8, seed=11)
    one = next(b for b in (sample(SC2D, np.random.default_rng(s)) for s in range(200)) if b.num_joints >= 2)
    bodies.append(Morphology(one.scenario, [n.copy() for n in one.nodes[:2]]))  # 1 joint: no edges
    buf = _buffer(SC2D, bodies, episodes=3)
    x, edges, labels, _ = buf.batch(buf.valid_indices(), torch.Generator().manual_seed(0), packed=True)
    assert int(buf.num_joints.min()) == 1
    results = []
    for sparse in (True, False):
        monkeypatch.setattr(M, "sparse_supported", lambda dt, s=sparse: s and dt == torch.float32)
        torch.manual_seed(3)
        model = GraphClassifier(buf.input_dim(), aggr=aggr, precision="fp32")
        logits = model(x, edges)
        torch.nn.functional.cross_entropy(logits, labels).backward()
        results.append((logits.detach(), [p.grad.clone() for p in model.parameters()]))
    (la, ga), (lb, gb) = results
    torch.testing.assert_close(la, lb, rtol=1e-5, atol=1e-6)
    for a, b in zip(ga, gb):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def test_packed_training_and_fitness_reproduce_the_padded_ones():
    """The same batches (permutation, last partial batch, noise draws), the same mathematics: the
    loss, the trained weights and every body's fitness agree to float rounding."""
    bodies = _bodies(SC2D, 30, seed=5)
    buf = _buffer(SC2D, bodies, episodes=9)  # 270 samples: the last batch of 128 is partial
    out = {}
    for layout in ("padded", "packed"):
        trainer = Trainer.fresh(buf, ClassifierConfig(layout=layout, precision="fp32"), seed=2)
        assert trainer.packed == (layout == "packed")
        stats = trainer.train(buf, 4, generator=7)
        out[layout] = (
            stats,
            fitness(trainer.model, buf, noise_seed=3),
            torch.cat([p.detach().reshape(-1) for p in trainer.model.parameters()]),
        )
    (sa, fa, wa), (sb, fb, wb) = out["padded"], out["packed"]
    assert sa.batches == sb.batches == 12 and sa.samples == sb.samples == 270
    assert sa.loss == pytest.approx(sb.loss, rel=1e-5) and sa.accuracy == pytest.approx(sb.accuracy, abs=1e-3)
    torch.testing.assert_close(wa, wb, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(fa.fitness, fb.fitness, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(np.argsort(-fa.fitness), np.argsort(-fb.fitness))
    # on the CPU the default layout is packed (the fast one), padded where a CUDA graph is captured
    assert Trainer.fresh(buf, seed=0).packed
    assert step_layout("auto", "cpu", True) == (True, False)
    assert step_layout("auto", "cuda:0", True) == (False, True)
    assert step_layout("auto", "cuda:0", False) == (False, False)
    # asked for, packed batches train eagerly on CUDA (a captured graph has static shapes)
    assert step_layout("packed", "cuda:0", True) == (True, False)
    assert step_layout("padded", "cuda:0", True) == (False, True)
    assert step_layout("packed", "cpu", True, kind="mlp") == (False, False)
    with pytest.raises(ValueError, match="classifier.layout"):
        ClassifierConfig(layout="ragged").validate()


def test_fused_equals_unfused():
    buf = _buffer(SC2D, _bodies(SC2D, 6), episodes=4)
    torch.manual_seed(1)
    a = GraphClassifier(buf.input_dim(), precision="fp32", fused=True)
    b = GraphClassifier(buf.input_dim(), precision="fp32", fused=False)
    b.load_state_dict(a.state_dict())
    x, adj, _, _ = buf.batch(torch.arange(buf.n_samples), torch.Generator().manual_seed(0))
    torch.testing.assert_close(a(x, adj), b(x, adj), rtol=1e-5, atol=1e-5)


# ---- doubled line-graph edges under sum aggregation (SPEC sections 4 and 8) -----------------
def _four_joint_2d_body():
    """0 root; 1 (end of 0) and 2 (start of 0) children of 0; 3 and 4 children of 1.
    Joints 0-3 are nodes 1-4; bodies {0,1}, {0,2}, {1,3}, {1,4}: pairs 0-1 (root), 0-2, 0-3, 2-3
    (node 1); joint 1 shares nothing with 2 or 3."""
    return Morphology(
        "2d",
        [
            Node(-1, np.array([0.5, 0.0, 0.0]), 0.05, 0.0, None),
            Node(0, np.array([0.0, 0.0, -0.4]), 0.05, 1.0, Joint("hinge_y", 40.0, 60.0)),
            Node(0, np.array([0.0, 0.0, -0.4]), 0.05, 0.0, Joint("hinge_y", 40.0, 60.0)),
            Node(1, np.array([0.3, 0.0, 0.0]), 0.05, 1.0, Joint("hinge_y", 40.0, 60.0)),
            Node(1, np.array([-0.3, 0.0, 0.0]), 0.05, 1.0, Joint("hinge_y", 40.0, 60.0)),
        ],
    )


FOUR_JOINT_EDGES = [  # every directed edge twice, sorted by (source, target)
    [0, 0, 0, 0, 0, 0, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3],
    [1, 1, 2, 2, 3, 3, 0, 0, 0, 0, 3, 3, 0, 0, 2, 2],
]


def _single_adj(J, pairs):
    a = torch.zeros(J, J)
    for s, t in pairs:
        a[t, s] = 1.0
    return a


def test_line_graph_lists_every_edge_twice():
    b = _four_joint_2d_body()
    feats, ei = line_graph(b, SC2D)
    assert b.num_joints == 4 and feats.shape[0] == 4
    assert ei.tolist() == FOUR_JOINT_EDGES
    assert joint_bodies(b).tolist() == [[0, 1], [0, 2], [1, 3], [1, 4]]


def test_buffer_adjacency_counts_doubled_edges():
    b = _four_joint_2d_body()
    buf = ClassifierBuffer(SC2D)
    buf.add_body(0, b, SC2D, np.zeros((1, 4), int), np.zeros((1, 5, 3), np.float32), np.ones(1, bool))
    want = torch.zeros(buf.jmax, buf.jmax)
    want[:4, :4] = 2.0 * _single_adj(4, {(0, 1), (0, 2), (0, 3), (1, 0), (2, 0), (2, 3), (3, 0), (3, 2)})
    torch.testing.assert_close(buf.adj[0], want)  # adj[i, j] = edges j -> i: 2 per neighbour


def test_sum_over_doubled_edges_is_twice_the_single_sum_and_mean_is_unchanged():
    b = _four_joint_2d_body()
    buf = ClassifierBuffer(SC2D)
    rng = np.random.default_rng(0)
    buf.add_body(
        0, b, SC2D, rng.integers(0, 4, (3, 4)), rng.normal(size=(3, 5, 3)).astype(np.float32), np.ones(3, bool)
    )
    x, adj2, _, _ = buf.batch(torch.arange(3), torch.Generator().manual_seed(0))
    adj1 = (adj2 > 0).float()
    assert adj2.max() == 2.0
    torch.manual_seed(0)
    model = GraphClassifier(buf.input_dim(), precision="fp32")
    assert model.aggr == "add"
    conv = model.convs[0]
    base = conv(x, torch.zeros_like(adj2))  # W_root x + b
    torch.testing.assert_close(conv(x, adj2) - base, 2.0 * (conv(x, adj1) - base), rtol=1e-5, atol=1e-5)
    assert not torch.allclose(model(x, adj2), model(x, adj1), atol=1e-4)
    mean = GraphClassifier(buf.input_dim(), aggr="mean", precision="fp32")
    mean.load_state_dict(model.state_dict())
    torch.testing.assert_close(mean(x, adj2), mean(x, adj1), rtol=1e-6, atol=1e-6)
    # PyG's GraphConv (default aggr: add) on the doubled edge list agrees with the dense default
    pyg = model.to_pyg()
    ei = torch.from_numpy(line_graph(b, SC2D)[1])
    for s in range(3):
        torch.testing.assert_close(model(x, adj2)[s, :4], pyg(x[s, :4], ei), rtol=1e-5, atol=1e-5)


def test_default_aggregation_is_sum_and_mean_is_a_key():
    assert ClassifierConfig().aggr == "add"
    assert make_model(SC2D, ClassifierConfig(precision="fp32"), seed=0).aggr == "add"
    assert make_model(SC2D, ClassifierConfig(precision="fp32", aggr="mean"), seed=0).aggr == "mean"
    with pytest.raises(ValueError, match="aggr"):
        GraphClassifier(10, aggr="sum")  # one name per choice: PyG's "add"
    with pytest.raises(ValueError, match="aggr"):
        ClassifierConfig.from_dict({"aggr": "max"})
    from tame_warp.config import RunConfig, build

    assert RunConfig().classifier.aggr == "add"
    assert build([("classifier.aggr", "mean")])[0].classifier.aggr == "mean"


def _arm_with_base(n_links=3):
    """SPEC section 2: node 0 a base capsule (no joint, extent (0.001, 0, 0), radius 0.0699),
    links 1..n each a z hinge at the end of the previous node (attachment 1)."""
    nodes = [Node(-1, np.array([0.001, 0.0, 0.0]), 0.0699, 0.0, None)]
    for i in range(n_links):
        nodes.append(Node(i, np.array([0.4 + 0.1 * i, 0.0, 0.0]), 0.05, 1.0, Joint("hinge_z", 120.0, 75.0)))
    return Morphology("reach", nodes)


def test_arm_with_base_has_nodes_minus_one_joints_and_reads_the_base():
    sc = load_scenario("reach", ["rollout.state_noise=0"])
    b = _arm_with_base(3)
    assert b.num_joints == b.num_nodes - 1 == 3 and b.joint_nodes() == [1, 2, 3]
    assert joint_bodies(b).tolist() == [[0, 1], [1, 2], [2, 3]]
    feats, ei = line_graph(b, sc)
    assert ei.tolist() == [[0, 0, 1, 1, 1, 1, 2, 2], [1, 1, 0, 0, 2, 2, 1, 1]]
    lo, hi = sc.morphology.radius
    # joint 0's parent limb is the base: extent / max, radius normalised, attachment 0
    np.testing.assert_allclose(feats[0, :5], [0.001 / 0.75, 0, 0, (0.0699 - lo) / (hi - lo), 0], atol=1e-6)
    np.testing.assert_allclose(feats[0, 5:10], [0.4 / 0.75, 0, 0, (0.05 - lo) / (hi - lo), 1], atol=1e-6)
    buf = ClassifierBuffer(sc)
    st = np.arange(2 * 4 * 3, dtype=np.float32).reshape(2, 4, 3)
    buf.add_body(0, b, sc, np.zeros((2, 3), int), st, np.ones(2, bool))
    x, _, labels, _ = buf.batch(torch.arange(2), None)
    F_ = buf.feat_dim
    for e in range(2):
        for j, (p, c) in enumerate(joint_bodies(b).tolist()):
            torch.testing.assert_close(x[e, j, F_ : F_ + 3], torch.from_numpy(st[e, p]))  # base xpos for j = 0
            torch.testing.assert_close(x[e, j, F_ + 3 :], torch.from_numpy(st[e, c]))
    assert (labels[:, 3:] == IGNORE_INDEX).all() and (labels[:, :3] == 0).all()


def test_segment_features_are_relative_to_the_root_start():
    """SPEC 4: limb start / end points at rest relative to the root's start (the root at 0)."""
    sc = load_scenario("3d")
    b = Morphology(
        "3d",
        [
            Node(-1, np.array([0.4, 0.2, 0.0]), 0.05, 0.0, None),
            Node(0, np.array([0.0, 0.3, -0.2]), 0.05, 0.5, Joint("hinge_y", 40.0, 60.0)),
            Node(1, np.array([0.1, 0.0, 0.3]), 0.05, 1.0, Joint("hinge_z", 40.0, 60.0)),
        ],
    )
    feats, _ = line_graph(b, sc)
    ld = 11
    root, n1, n2 = feats[0, :ld], feats[0, ld : 2 * ld], feats[1, ld : 2 * ld]
    np.testing.assert_allclose(root[5:], [0, 0, 0, 0.4, 0.2, 0.0], atol=1e-6)
    np.testing.assert_allclose(n1[5:], [0.2, 0.1, 0.0, 0.2, 0.4, -0.2], atol=1e-6)
    np.testing.assert_allclose(n2[5:], [0.2, 0.4, -0.2, 0.3, 0.4, 0.1], atol=1e-6)
    np.testing.assert_allclose(feats[1, :ld], n1, atol=1e-6)  # joint 1's parent limb is node 1


# ---- buffer layout -------------------------------------------------------------------------
def test_buffer_layout_and_joint_inputs():
    sc = load_scenario("2d", ["rollout.state_noise=0"])
    bodies = _bodies(sc, 5, seed=1)
    buf = _buffer(sc, bodies, episodes=3)
    assert max_joints(sc) == 9 and state_slots(sc) == 10
    assert buf.node_feats.shape == (5, 9, buf.feat_dim) and buf.adj.shape == (5, 9, 9)
    assert buf.labels.shape == (15, 9)
    x, adj, labels, body = buf.batch(torch.arange(buf.n_samples), None)
    for s in range(buf.n_samples):
        b = bodies[int(body[s])]
        J = b.num_joints
        feats, _ = line_graph(b, sc)
        st = buf.states[s]
        jb = joint_bodies(b)
        np.testing.assert_allclose(x[s, :J, : buf.feat_dim].numpy(), feats)
        np.testing.assert_allclose(x[s, :J, buf.feat_dim : buf.feat_dim + 3].numpy(), st[jb[:, 0]].numpy())
        np.testing.assert_allclose(x[s, :J, buf.feat_dim + 3 :].numpy(), st[jb[:, 1]].numpy())
        assert (x[s, J:] == 0).all() and (labels[s, J:] == IGNORE_INDEX).all() and (labels[s, :J] >= 0).all()
        assert (adj[s, J:] == 0).all() and (adj[s, :, J:] == 0).all()


def test_arm_root_joint_reads_world_zero_and_boxes_for_push():
    for name in ("reach", "push"):
        sc = load_scenario(name, ["rollout.state_noise=0"])
        bodies = _bodies(sc, 4, seed=2)
        buf = _buffer(sc, bodies, episodes=2)
        x, _, _, body = buf.batch(torch.arange(buf.n_samples), None)
        F_ = buf.feat_dim
        for s in range(buf.n_samples):
            b = bodies[int(body[s])]
            st = buf.states[s]
            if name == "reach":
                # a root joint to the world reads zeros; with the base (SPEC 2, a jointless
                # root) joint 0 is link 1's and reads the base's row like any parent
                for j, (p, c) in enumerate(joint_bodies(b).tolist()):
                    want_p = torch.zeros(3) if p < 0 else st[p]
                    torch.testing.assert_close(x[s, j, F_ : F_ + 3], want_p)
                    torch.testing.assert_close(x[s, j, F_ + 3 :], st[c])
                assert (joint_bodies(b)[:, 0] < 0).sum() == (b.nodes[0].joint is not None)
            else:
                for j in range(b.num_joints):
                    torch.testing.assert_close(x[s, j, F_:], st[:2].reshape(6))


def test_add_body_rejects_bad_shapes():
    buf = ClassifierBuffer(SC2D)
    b = _bodies(SC2D, 1)[0]
    J, N = b.num_joints, b.num_nodes
    with pytest.raises(ValueError, match="labels shape"):
        buf.add_body(0, b, SC2D, np.zeros((4, J + 1), int), np.zeros((4, N, 3)), np.ones(4, bool))
    with pytest.raises(ValueError, match="states shape"):
        buf.add_body(0, b, SC2D, np.zeros((4, J), int), np.zeros((4, N + 1, 3)), np.ones(4, bool))
    with pytest.raises(ValueError, match="labels must be"):
        buf.add_body(0, b, SC2D, np.full((4, J), 4), np.zeros((4, N, 3)), np.ones(4, bool))
    buf.add_body(0, b, SC2D, np.zeros((4, J), int), np.zeros((4, N, 3)), np.ones(4, bool))
    with pytest.raises(ValueError, match="already"):
        buf.add_body(0, b, SC2D, np.zeros((4, J), int), np.zeros((4, N, 3)), np.ones(4, bool))


# ---- noise ---------------------------------------------------------------------------------
def test_noise_per_value_statistics():
    sc = load_scenario("2d")  # per_value, std 0.05
    bodies = _bodies(sc, 4)
    buf = _buffer(sc, bodies, episodes=256)
    idx = torch.arange(buf.n_samples)
    clean = torch.cat([buf.states, torch.zeros(buf.n_samples, 1, 3)], 1)
    noisy = buf.noisy_states(idx, torch.Generator().manual_seed(0))
    d = (noisy - clean)[:, : buf.kmax]
    assert noisy.shape == (buf.n_samples, buf.kmax + 1, 3)
    assert (noisy[:, -1] == 0).all()  # world row: no noise
    assert abs(d.std().item() - 0.05) < 0.002 and abs(d.mean().item()) < 0.001
    # independent per value: different rows and coordinates are uncorrelated
    corr = np.corrcoef(d[:, 0, 0].numpy(), d[:, 1, 0].numpy())[0, 1]
    assert abs(corr) < 0.08 and (d[:, 0, 0] != d[:, 1, 0]).any()
    # the same noisy body xyz is seen by both joints that read it (noise is on s_T)
    x, _, _, body = buf.batch(idx, torch.Generator().manual_seed(0))
    noisy = buf.noisy_states(idx, torch.Generator().manual_seed(0))
    F_ = buf.feat_dim
    for s in range(0, buf.n_samples, 97):
        jb = joint_bodies(bodies[int(body[s])])
        J = jb.shape[0]
        torch.testing.assert_close(x[s, :J, F_ + 3 :], noisy[s, jb[:, 1]])
    # fresh per batch: another draw differs
    assert not torch.equal(buf.noisy_states(idx, torch.Generator().manual_seed(1)), noisy)


@pytest.mark.parametrize("name", ["reach", "push"])
def test_noise_shared_offset_statistics(name):
    sc = load_scenario(name)  # shared_offset, std 0.2
    assert sc.rollout.state_noise_mode == "shared_offset"
    buf = _buffer(sc, _bodies(sc, 4), episodes=512)
    idx = torch.arange(buf.n_samples)
    noisy = buf.noisy_states(idx, torch.Generator().manual_seed(0))[:, : buf.kmax]
    d = noisy - buf.states
    K = 2 if name == "push" else int(buf.num_nodes.min())
    # one xyz offset per sample, the same for every body (or both boxes)
    torch.testing.assert_close(d[:, :K], d[:, :1].expand(-1, K, -1), rtol=0, atol=1e-6)
    off = d[:, 0]
    assert abs(off.std().item() - 0.2) < 0.01
    c = np.corrcoef(off.numpy().T)
    assert np.abs(c - np.eye(3)).max() < 0.08  # x, y, z offsets independent


# ---- training ------------------------------------------------------------------------------
@pytest.mark.slow
def test_learns_separable_toy_problem():
    buf = _buffer(SC2D, _bodies(SC2D, 16, seed=5), episodes=32)
    trainer = Trainer.fresh(buf, ClassifierConfig(precision="fp32"), seed=0)
    model = trainer.model
    before = fitness(model, buf, noise_seed=0)
    # 30 epochs: under the default sum over doubled edges (SPEC 4) the neighbours' messages
    # outweigh a joint's own signal at first, so this toy needs ~2x the epochs mean needs (12)
    stats = trainer.train(buf, epochs=30, generator=0)
    after = fitness(model, buf, noise_seed=1)
    assert stats.batches == 30 * math.ceil(buf.n_valid / 128) and stats.samples == buf.n_valid
    assert stats.seconds > 0 and stats.samples_per_s > 0
    assert stats.last_epoch_accuracy > 0.9, stats
    assert np.nanmean(after.accuracy) > 0.9
    assert np.nanmean(before.accuracy) < 0.5
    assert (after.fitness > before.fitness).all()


def test_training_is_seeded_and_shuffles():
    """Same generator -> same weights; another seed (noise off: only the shuffle differs) -> other."""
    sc = load_scenario("2d", ["rollout.state_noise=0"])
    buf = _buffer(sc, _bodies(sc, 12, seed=4), episodes=32)

    def weights(seed):
        t = Trainer.fresh(buf, ClassifierConfig(precision="fp32"), seed=0)
        t.train(buf, epochs=1, generator=seed)
        return torch.cat([p.detach().reshape(-1) for p in t.model.parameters()])

    assert torch.equal(weights(0), weights(0))
    assert not torch.allclose(weights(0), weights(1), atol=1e-6)


def test_unlearnable_labels_stay_at_chance():
    sc = load_scenario("2d")
    bodies = _bodies(sc, 16, seed=6)
    buf = _buffer(sc, bodies, episodes=32, gains=[0.0] * 16)  # states carry no label information
    trainer = Trainer.fresh(buf, ClassifierConfig(precision="fp32"), seed=0)
    trainer.train(buf, epochs=4, generator=0)
    res = fitness(trainer.model, buf, noise_seed=3)
    assert np.nanmean(res.accuracy) < 0.35
    assert np.all(res.ce > LOG_CLASSES - 0.1)


def test_mlp_variant_cheetah():
    sc = load_scenario("cheetah")
    from tame_warp.morphology import cheetah

    bodies = [cheetah() for _ in range(24)]
    buf = _buffer(sc, bodies, episodes=32)
    assert buf.kind == "mlp"
    b = bodies[0]
    slots = np.array(b.joint_nodes()) - 1
    lab = buf.labels[: buf.n_samples]
    assert (lab[:, slots] >= 0).all()
    other = np.setdiff1d(np.arange(buf.jmax), slots)
    assert (lab[:, other] == IGNORE_INDEX).all()
    x, adj, _, _ = buf.batch(torch.arange(4), None)
    assert adj is None and x.shape == (4, buf.input_dim())
    trainer = Trainer.fresh(buf, ClassifierConfig(precision="fp32"), seed=0)
    assert trainer.model.kind == "mlp"
    trainer.train(buf, epochs=20, generator=0)
    res = fitness(trainer.model, buf, noise_seed=0)
    assert np.nanmean(res.accuracy) > 0.9


# ---- fitness -------------------------------------------------------------------------------
def test_fitness_formula_by_hand():
    """fitness() against logits of the PyG model on hand-built inputs, CE and means by hand."""
    sc = load_scenario("2d", ["rollout.state_noise=0"])
    bodies = _bodies(sc, 3, seed=7)
    invalid = [np.array([True, False, True, True]), np.ones(4, bool), np.array([False, True, True, False])]
    buf = _buffer(sc, bodies, episodes=4, invalid=invalid, gains=[0.5, 0.2, 1.0])
    trainer = Trainer.fresh(buf, ClassifierConfig(precision="fp32"), seed=0)
    trainer.train(buf, epochs=2, generator=0)
    pyg = trainer.model.to_pyg()
    res = fitness(trainer.model, buf, sc, lam=0.25, noise_seed=0)
    for i, b in enumerate(bodies):
        feats, ei = line_graph(b, sc)
        jb = joint_bodies(b)
        s0 = int(buf.sample_start[i])
        ces, hits = [], []
        for e in range(4):
            if not invalid[i][e]:
                continue
            st = buf.states[s0 + e].numpy().astype(np.float64)
            par = np.where(jb[:, :1] >= 0, st[np.maximum(jb[:, 0], 0)], 0.0)
            x = np.concatenate([feats, par, st[jb[:, 1]]], axis=1)
            logits = pyg(torch.tensor(x, dtype=torch.float32), torch.from_numpy(ei)).double().detach().numpy()
            lab = buf.labels[s0 + e, : b.num_joints].numpy()
            logp = (
                logits
                - np.log(np.exp(logits - logits.max(1, keepdims=True)).sum(1, keepdims=True))
                - logits.max(1, keepdims=True)
            )
            ces += list(-logp[np.arange(len(lab)), lab])
            hits += list(logits.argmax(1) == lab)
        ce_m = np.mean(ces)
        k = b.num_joints
        expect = math.log(k) ** 0.25 * (math.log(4) - ce_m)
        assert res.body_ids[i] == 100 + i
        assert res.fitness[i] == pytest.approx(expect, rel=1e-4, abs=1e-5)
        assert res.ce[i] == pytest.approx(ce_m, rel=1e-4)
        assert res.accuracy[i] == pytest.approx(np.mean(hits))
        assert res.valid_episodes[i] == invalid[i].sum()
    assert tame_fitness_formula(np.array([0.5]), np.array([1]), 0.25)[0] == 0.0
    assert tame_fitness_formula(np.array([0.5]), np.array([1]), 0.0)[0] == pytest.approx(LOG_CLASSES - 0.5)


def test_fitness_uses_noise():
    sc = load_scenario("2d")  # noise 0.05
    buf = _buffer(sc, _bodies(sc, 4), episodes=8, gains=[0.05] * 4)
    model = make_model(buf, ClassifierConfig(precision="fp32"), seed=0)
    a = fitness(model, buf, noise_seed=0).fitness
    b = fitness(model, buf, noise_seed=0).fitness
    c = fitness(model, buf, noise_seed=1).fitness
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_invalid_episodes_excluded_and_no_valid_body_is_lowest():
    sc = load_scenario("2d")
    bodies = _bodies(sc, 4, seed=8)
    E = 16
    invalid = [np.ones(E, bool), np.r_[np.zeros(8, bool), np.ones(8, bool)], np.zeros(E, bool), np.ones(E, bool)]
    buf = _buffer(sc, bodies, episodes=E, invalid=invalid)
    assert buf.n_samples == 4 * E and buf.n_valid == 40
    v = buf.valid_indices()
    assert v.shape == (40,) and buf.valid[v].all()
    trainer = Trainer.fresh(buf, ClassifierConfig(precision="fp32"), seed=0)
    model = trainer.model
    stats = trainer.train(buf, epochs=1, generator=0)
    assert stats.samples == 40
    res = fitness(model, buf, noise_seed=0)
    assert res.fitness[2] == -np.inf and np.isnan(res.accuracy[2]) and res.valid_episodes[2] == 0
    assert np.isfinite(res.fitness[[0, 1, 3]]).all()
    assert res.ranking()[-1] == 102
    # garbage in the invalid episodes' storage changes nothing
    before = fitness(model, buf, noise_seed=0).fitness
    s0 = int(buf.sample_start[1])
    buf.storage["states"][s0 : s0 + 8] = 1e6
    buf.storage["labels"][s0 : s0 + 8, : bodies[1].num_joints] = 3
    np.testing.assert_array_equal(fitness(model, buf, noise_seed=0).fitness, before)
    var = variance_fitness(buf)
    assert var.fitness[2] == -np.inf and np.isfinite(var.fitness[[0, 1, 3]]).all()


def test_variance_fitness_by_hand():
    sc = load_scenario("2d")
    bodies = _bodies(sc, 3, seed=9)
    invalid = [np.ones(6, bool), np.array([True, True, False, True, False, True]), np.ones(6, bool)]
    buf = _buffer(sc, bodies, episodes=6, invalid=invalid, gains=[0.1, 1.0, 3.0])
    res = variance_fitness(buf)
    for i, b in enumerate(bodies):
        s0 = int(buf.sample_start[i])
        st = buf.states[s0 : s0 + 6][torch.from_numpy(invalid[i])][:, : b.num_nodes].numpy().astype(np.float64)
        assert res.fitness[i] == pytest.approx(st.var(axis=0).mean(), rel=1e-9)
    assert res.fitness[0] < res.fitness[1] < res.fitness[2]


# ---- persistence ---------------------------------------------------------------------------
def test_buffer_save_load_round_trip(tmp_path):
    sc = load_scenario("2d")
    bodies = _bodies(sc, 6, seed=10)
    inv = [np.r_[np.zeros(2, bool), np.ones(6, bool)]] + [np.ones(8, bool)] * 5
    buf = _buffer(sc, bodies[:5], episodes=8, invalid=inv[:5])
    path = tmp_path / "buf.pt"
    buf.save(path)
    back = ClassifierBuffer.load(path, sc)
    assert back.n_bodies == 5 and back.n_samples == 40 and back.kind == buf.kind
    for name in buf.storage:
        assert torch.equal(getattr(back, name), getattr(buf, name)), name
    assert back.index_of(103) == 3
    model = make_model(buf, ClassifierConfig(precision="fp32"), seed=0)
    np.testing.assert_array_equal(fitness(model, back, noise_seed=0).fitness, fitness(model, buf, noise_seed=0).fitness)
    # it keeps growing after a load
    lab = np.zeros((8, bodies[5].num_joints), int)
    back.add_body(999, bodies[5], sc, lab, np.zeros((8, bodies[5].num_nodes, 3)), np.ones(8, bool))
    assert back.n_bodies == 6 and back.index_of(999) == 5
    with pytest.raises(ValueError, match="scenario"):
        ClassifierBuffer.load(path, load_scenario("3d"))


def _same_weights(a, b):
    return all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))


@pytest.mark.parametrize("scenario", ["2d", "cheetah"])
def test_reset_is_a_fresh_model_and_a_fresh_adam(scenario):
    """SPEC 4's re-initialisation in place: exactly the weights `make_model` draws from the seed,
    a new Adam, and training from there equals training a new Trainer made with that seed."""
    sc = load_scenario(scenario)
    if scenario == "cheetah":
        from tame_warp.morphology import cheetah

        bodies = [cheetah() for _ in range(4)]
    else:
        bodies = _bodies(sc, 4)
    buf = _buffer(sc, bodies, episodes=8)
    cfg = ClassifierConfig(precision="fp32")
    trainer = Trainer.fresh(buf, cfg, seed=0)
    model, adam = trainer.model, trainer.optimizer
    trainer.train(buf, epochs=1, generator=0)
    trainer.train(buf, epochs=1, generator=1)
    assert trainer.optimizer is adam and adam.state  # Adam carries over between calls
    trained = {k: v.clone() for k, v in model.state_dict().items()}
    trainer.reset(seed=1)
    assert trainer.model is model and trainer.optimizer is not adam and not trainer.optimizer.state
    assert _same_weights(model, make_model(buf, cfg, seed=1))
    assert not all(torch.equal(trained[k], v) for k, v in model.state_dict().items())
    fresh = Trainer.fresh(buf, cfg, seed=1)
    a, b = trainer.train(buf, epochs=2, generator=5), fresh.train(buf, epochs=2, generator=5)
    assert _same_weights(trainer.model, fresh.model) and (a.loss, a.accuracy) == (b.loss, b.accuracy)


def _round_trip(obj):
    """`obj` through torch.save / torch.load's bytes, as a checkpoint file holds it."""
    f = io.BytesIO()
    torch.save(obj, f)
    f.seek(0)
    return f


def test_trainer_state_dict_resumes_exactly():
    """What a run checkpoints ("model", "optimizer") restores a Trainer that goes on exactly as the
    one that was saved."""
    buf = _buffer(SC2D, _bodies(SC2D, 6), episodes=8)
    cfg = ClassifierConfig(precision="fp32")
    trainer = Trainer.fresh(buf, cfg, seed=0)
    trainer.train(buf, epochs=2, generator=0)
    saved = torch.load(_round_trip(trainer.state_dict()), weights_only=True)
    assert set(saved) == {"model", "optimizer"}
    back = Trainer.fresh(buf, cfg, seed=7)
    back.load_state_dict(saved)
    assert _same_weights(back.model, trainer.model)
    trainer.train(buf, epochs=1, generator=3)
    back.train(buf, epochs=1, generator=3)
    assert _same_weights(back.model, trainer.model)


def test_padded_last_batch_changes_nothing():
    """The fixed-shape last batch (repeats with labels -100) gives the loss and gradients of the
    short batch."""
    sc = load_scenario("2d", ["rollout.state_noise=0"])
    buf = _buffer(sc, _bodies(sc, 3), episodes=10)
    model = make_model(buf, ClassifierConfig(precision="fp32"), seed=0)
    idx = torch.arange(buf.n_samples)
    pad = torch.cat([idx, idx[:1].expand(128 - len(idx))])
    grads = []
    for sel, n_lab in ((idx, len(idx)), (pad, len(idx))):
        x, adj, y, _ = buf.batch(sel, None)
        y[n_lab:] = IGNORE_INDEX
        loss = F.cross_entropy(model(x, adj).reshape(-1, 4), y.reshape(-1), ignore_index=IGNORE_INDEX)
        model.zero_grad()
        loss.backward()
        grads.append((loss.detach(), [p.grad.clone() for p in model.parameters()]))
    torch.testing.assert_close(grads[0][0], grads[1][0], rtol=1e-5, atol=1e-6)
    for a, b in zip(grads[0][1], grads[1][1]):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)  # GEMM blocking differs with n


# ---- bf16 ----------------------------------------------------------------------------------
def _spearman(a, b):
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    return float(np.corrcoef(ra, rb)[0, 1])


@pytest.mark.skipif(not bf16_supported(), reason="no native bf16 on this CPU")
def test_bf16_keeps_fitness_ranking():
    """fp32 and bf16 from the same init, same data and noise: same fitness ranking."""
    sc = load_scenario("2d")
    n = 40
    rng = np.random.default_rng(11)
    gains = rng.uniform(0.0, 0.3, n)  # graded difficulty -> spread of fitness
    buf = _buffer(sc, _bodies(sc, n, seed=11), episodes=16, gains=gains)
    res = {}
    for p in ("fp32", "bf16"):
        trainer = Trainer.fresh(buf, ClassifierConfig(precision=p), seed=0)
        trainer.train(buf, epochs=6, generator=0)
        res[p] = fitness(trainer.model, buf, noise_seed=0).fitness
    rho = _spearman(res["fp32"], res["bf16"])
    top = len(set(np.argsort(-res["fp32"])[:8]) & set(np.argsort(-res["bf16"])[:8]))
    assert rho >= 0.95, rho
    assert top >= 6, top
    # and the ranking is not trivial: it follows the per-body signal strength
    assert _spearman(res["fp32"], gains) > 0.5


# ---- CUDA graphs (run on a GPU machine; CI has none) ---------------------------------------
@pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA graphs need a CUDA device")
def test_cuda_graph_training_equals_eager():
    """The captured step trains like the eager loop: same data without noise, same seed -> the
    same weights (to rounding), padded last batches included; warm-up leaves no trace; Adam
    state survives a second call; a grown buffer is re-captured; after a reset (a new Adam) the
    step is captured again and still trains like the eager loop."""
    sc = load_scenario("2d", ["rollout.state_noise=0"])
    buf = _buffer(sc, _bodies(sc, 10, seed=2), episodes=30).to("cuda")  # 300 samples: a padded batch

    def run(graphs, calls=2):
        t = Trainer.fresh(buf, ClassifierConfig(precision="fp32", cuda_graphs=graphs), seed=0, device="cuda")
        for c in range(calls):
            stats = t.train(buf, epochs=2, generator=c)
        return t, stats

    def assert_trained_alike(a, b):
        for x, y in zip(a.model.parameters(), b.model.parameters()):
            torch.testing.assert_close(x, y, rtol=1e-3, atol=1e-5)

    (eager, se), (graphed, sg) = run(False), run(True)
    assert graphed.graphed and graphed.graph is not None and not eager.graphed and eager.graph is None
    assert_trained_alike(eager, graphed)
    assert se.batches == sg.batches and abs(se.loss - sg.loss) < 1e-4 and abs(se.accuracy - sg.accuracy) < 1e-6
    key = graphed.graph.key
    more = _bodies(sc, 40, seed=9)
    rng = np.random.default_rng(0)
    for i, b in enumerate(more):  # grows the buffer's storage: the old graph must not be reused
        lab = rng.integers(0, 4, size=(30, b.num_joints))
        buf.add_body(500 + i, b, sc, lab, _signal_states(b, lab, rng), np.ones(30, bool))
    graphed.train(buf, epochs=1, generator=5)
    assert graphed.graph.key != key
    eager.train(buf, epochs=1, generator=5)
    assert_trained_alike(eager, graphed)
    for t in (eager, graphed):
        t.reset(seed=3)
        assert t.graph is None
        t.train(buf, epochs=2, generator=6)
    assert graphed.graph is not None
    assert_trained_alike(eager, graphed)


# ---- re-initialisation timing (SPEC section 4) ----------------------------------------------
def test_fresh_classifier_generations_are_the_releases():
    from tame_warp.evolve import fresh_classifier

    # generation 0 trains on a new model anyway (the model is None); the resets come right after
    # generation 12's (24's, 36's, 48's) children, so 13, 25, 37 and 49 train from scratch
    assert [g for g in range(60) if fresh_classifier(g, 12)] == [13, 25, 37, 49]
    assert [g for g in range(8) if fresh_classifier(g, 3)] == [4, 7]
    assert [g for g in range(5) if fresh_classifier(g, 1)] == [2, 3, 4]
    assert not any(fresh_classifier(g, 0) for g in range(100))  # the no-resets ablation


def test_tiny_run_trains_from_a_fresh_model_at_the_releases_generations(tmp_path, monkeypatch):
    """A real (tiny) TAME loop: which generations start from a new q_phi and a new Adam."""
    from tame_warp import evolve
    from tame_warp.config import build

    cfg, sc, ov = build(
        [
            ("scenario", "2d"),
            ("backend", "native"),
            ("progress", False),
            ("generations", 10),
            ("population", 2),
            ("episodes", 2),
            ("classifier.epochs", 1),
            ("classifier.reset_every", 4),
            ("precision", "fp32"),
            ("rollout.steps", 5),
            ("out", str(tmp_path / "run")),
        ]
    )
    evo = evolve.make_evolution(cfg, sc, ov, tmp_path / "run", log=lambda *a: None)
    monkeypatch.setattr(evo, "write_outputs", lambda: None)
    monkeypatch.setattr(evo, "checkpoint", lambda: None)
    tame = evo.strategy
    made, fresh = [], []
    real_fresh, real_reset, real_score = Trainer.fresh.__func__, Trainer.reset, tame.score
    current = {}

    def new_trainer(cls, *a, **k):
        made.append(current["g"])
        return real_fresh(cls, *a, **k)

    def reset(self, seed=None):
        made.append(current["g"])
        real_reset(self, seed)

    def score(generation, epochs):
        current["g"] = generation
        before = tame.trainer
        adam = None if before is None else before.optimizer
        out = real_score(generation, epochs)
        assert before is None or tame.trainer is before  # one q_phi, re-initialised in place
        if tame.trainer.optimizer is not adam:
            fresh.append(generation)
        return out

    monkeypatch.setattr(Trainer, "fresh", classmethod(new_trainer))
    monkeypatch.setattr(Trainer, "reset", reset)
    monkeypatch.setattr(tame, "score", score)
    evo.run(progress=False)
    # reset_every = 4: new models after generation 4's and 8's children -> generations 5 and 9
    assert made == fresh == [0, 5, 9]
