"""q_phi on packed graphs (only real joints) vs padded to Jmax vs a torch-geometric reference
trained the release's way, on a collapsed buffer and a random one, side by side in one run.

    python benchmarks/classifier_packed.py [--bodies 1464] [--episodes 32] [--threads 1 2] [--json FILE]

Buffers (synthetic final states: timing does not depend on their values; 2d, Jmax 9):
- collapsed: the joint counts of the release's own final 2d population (shared/release/README.md:
  of 1,463 bodies 797 have 2 joints, 457 have 3, 117 have 4, the rest 5-9), made from sampled
  bodies cut to their first k + 1 nodes (a prefix of a topological order is a tree);
- random: sampled bodies as they come (~7 joints).
Per buffer and thread count, each variant trains one epoch over every sample (batch 128, Adam
1e-3, 3 x GraphConv 192, sum over the doubled edges) and scores every sample once (fitness):
- padded / packed: `tame_warp.classifier.Trainer` with classifier layout padded / packed (on CUDA:
  padded is the captured step, packed trains eagerly; each runs once untimed first);
- pyg: the release's way, `torch_geometric.loader.DataLoader` over one `Data` object per sample
  (x = node features + state, the doubled edge list, y), shuffled, collated per batch, PyG's
  GraphConv layers; scoring batches of 4,096 through the same DataLoader.
- floor: only the matrix products of the packed variant's training steps (the same shapes, the
  forward's and the backward's, on preallocated tensors): what the same arithmetic costs at
  this CPU's sgemm rate with no other work. The reference cannot be beaten by more than its
  time over the floor's.
The variants run round-robin `--reps` times; the table gives the median samples per second.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np
import torch
import torch.nn.functional as F

from tame_warp import classifier as C
from tame_warp.experiment import provenance
from tame_warp.morphology import Morphology, line_graph, sample
from tame_warp.scenarios import load_scenario

RELEASE_FINAL_2D = {2: 797, 3: 457, 4: 117}  # the rest (92) spread over 5-9 joints


def cut(body: Morphology, joints: int) -> Morphology:
    """The body's first joints + 1 nodes (a parent precedes its children: still a tree)."""
    return Morphology(body.scenario, [n.copy() for n in body.nodes[: joints + 1]])


def joint_plan(kind: str, n: int, rng) -> list[int | None]:
    if kind == "random":
        return [None] * n
    total = sum(RELEASE_FINAL_2D.values()) + 92
    plan = []
    for k, c in RELEASE_FINAL_2D.items():
        plan += [k] * round(c * n / total)
    plan += [int(k) for k in rng.integers(5, 10, size=max(0, n - len(plan)))]
    return plan[:n]


def make_buffer(sc, kind: str, n: int, episodes: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    buf, edges = C.ClassifierBuffer(sc), []
    for i, k in enumerate(joint_plan(kind, n, rng)):
        b = sample(sc, rng)
        if k is not None and b.num_joints > k:
            b = cut(b, k)
        lab = rng.integers(0, 4, size=(episodes, b.num_joints))
        st = rng.normal(0, 0.5, size=(episodes, b.num_nodes, 3)).astype(np.float32)
        buf.add_body(i, b, sc, lab, st, np.ones(episodes, bool))
        edges.append(torch.as_tensor(np.asarray(line_graph(b, sc)[1], dtype=np.int64)).reshape(2, -1))
    return buf, edges


def ours(buf, layout: str, epochs: int = 1):
    cfg = C.ClassifierConfig(layout=layout, precision="auto")
    trainer = C.Trainer.fresh(buf, cfg, seed=0, device=buf.device)

    def epoch():
        trainer.train(buf, epochs, generator=0)
        sync(buf.device)

    def score():
        C.predict(trainer.model, buf, None, 0, layout=layout)
        sync(buf.device)

    return epoch, score


def matmul_floor(buf, batch_size: int = 128, hidden: int = 192):
    """One epoch of the packed training step's matrix products alone: per batch (its real joint
    count n) the forward's 7 and the backward's 10 products of `GraphClassifier` (first layer
    [x, Ax] @ W, then per layer x W_root and x W_rel, the head) with the same shapes."""
    d = buf.input_dim()
    counts = buf.num_joints.index_select(0, buf.sample_body)
    g = torch.Generator().manual_seed(0)
    mats = {}

    def mat(r, c):
        if (r, c) not in mats:
            mats[r, c] = torch.randn(r, c, generator=g)
        return mats[r, c]

    def epoch():
        perm = torch.randperm(buf.n_samples, generator=g)
        for lo in range(0, buf.n_samples, batch_size):
            n = int(counts[perm[lo : lo + batch_size]].sum())
            x1, h, w1, w, wh = mat(n, 2 * d), mat(n, hidden), mat(2 * d, hidden), mat(hidden, hidden), mat(hidden, 4)
            torch.mm(x1, w1)  # forward: layer 1 (aggregate first), 2 x 2 transforms, head
            for _ in range(4):
                torch.mm(h, w)
            torch.mm(h, wh)
            gh = mat(n, 4)
            torch.mm(h.t(), gh)  # backward: head dW, dx
            torch.mm(gh, wh.t())
            for _ in range(2):  # layers 3, 2: dW_root, dW_rel, dx through both
                torch.mm(h.t(), h)
                torch.mm(h.t(), h)
                torch.mm(h, w.t())
                torch.mm(h, w.t())
            torch.mm(x1.t(), h)  # layer 1: dW only (the input needs no gradient)

    return epoch, None


def pyg(buf, edges):
    """The release's way: one Data per sample, DataLoader collation every batch."""
    from torch_geometric.data import Data
    from torch_geometric.loader import DataLoader

    model = C.make_model(buf, C.ClassifierConfig(precision="fp32"), seed=0).to_pyg()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    x_all, _, y_all, body = buf.batch(torch.arange(buf.n_samples), g)
    data = []
    for s in range(buf.n_samples):
        b = int(body[s])
        J = int(buf.num_joints[b])
        data.append(Data(x=x_all[s, :J].clone(), edge_index=edges[b], y=y_all[s, :J].clone()))
    train_loader = DataLoader(data, batch_size=128, shuffle=True)
    score_loader = DataLoader(data, batch_size=4096, shuffle=False)

    def epoch():
        for batch in train_loader:
            loss = F.cross_entropy(model(batch.x, batch.edge_index), batch.y)
            opt.zero_grad()
            loss.backward()
            opt.step()

    @torch.no_grad()
    def score():
        for batch in score_loader:
            F.cross_entropy(model(batch.x, batch.edge_index), batch.y, reduction="none")

    return epoch, score


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bodies", type=int, default=1464)
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--buffers", nargs="+", default=["collapsed", "random"])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--device", default="cpu", help="cpu or cuda:0 (on CUDA: padded is the captured-graph path)")
    ap.add_argument(
        "--epochs",
        type=int,
        default=1,
        help="epochs per timed training (15 = a 2d generation, SPEC 4); the rates stay per sample",
    )
    ap.add_argument("--no-pyg", action="store_true", help="skip the torch-geometric reference")
    ap.add_argument("--json")
    a = ap.parse_args()
    sc = load_scenario("2d")
    rows = []
    for kind in a.buffers:
        buf, edges = make_buffer(sc, kind, a.bodies, a.episodes)
        buf.to(a.device)
        mean_joints = float(buf.num_joints.double().mean())
        variants = {"padded": ours(buf, "padded", a.epochs), "packed": ours(buf, "packed", a.epochs)}
        if not a.no_pyg:
            variants["pyg"] = pyg(buf, edges)
        if a.device == "cpu":
            variants["floor"] = matmul_floor(buf)
        for threads in a.threads:
            torch.set_num_threads(threads)
            times = {name: {"train": [], "score": []} for name in variants}
            if a.device != "cpu":  # CUDA: context, cuBLAS and graph capture before anything is timed
                for epoch, score in variants.values():
                    epoch()
                    if score:
                        score()
            for _ in range(a.reps):
                for name, (epoch, score) in variants.items():
                    times[name]["train"].append(timed(epoch))
                    times[name]["score"].append(timed(score) if score else float("nan"))
            for name in variants:
                tr, sc_s = statistics.median(times[name]["train"]), statistics.median(times[name]["score"])
                rows.append(
                    {
                        "buffer": kind,
                        "mean_joints": round(mean_joints, 2),
                        "threads": threads,
                        "variant": name,
                        "device": a.device,
                        "samples": buf.n_samples,
                        "epochs": a.epochs if name in ("padded", "packed") else 1,
                        "train_s": round(tr, 3),
                        "train_epoch_s": round(tr / (a.epochs if name in ("padded", "packed") else 1), 3),
                        "train_samples_per_s": round(
                            buf.n_samples * (a.epochs if name in ("padded", "packed") else 1) / tr
                        ),
                        "score_s": round(sc_s, 3),
                        "generation_s": round(tr + sc_s, 3) if name in ("padded", "packed") else None,
                    }
                )
                print(json.dumps(rows[-1]), flush=True)
    machine = (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}, "
        f"precision {C.resolve_precision('auto')}"
    )
    if a.device.startswith("cuda"):
        machine += f", {torch.cuda.get_device_name(torch.device(a.device))}"
    print(f"\nmachine: {machine}")
    print(
        "| buffer (mean joints) | threads | variant | train samples/s | x pyg | epoch s | score all s | x pyg | "
        "generation s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ref = next(
            (x for x in rows if x["buffer"] == r["buffer"] and x["threads"] == r["threads"] and x["variant"] == "pyg"),
            None,
        )
        train_x = f"{r['train_samples_per_s'] / ref['train_samples_per_s']:.2f}" if ref else "-"
        score_x = f"{ref['score_s'] / r['score_s']:.2f}" if ref and r["score_s"] == r["score_s"] else "-"
        print(
            f"| {r['buffer']} ({r['mean_joints']}) | {r['threads']} | {r['variant']} | {r['train_samples_per_s']:,} | "
            f"{train_x} | {r['train_epoch_s']} | {r['score_s']} | {score_x} | {r['generation_s'] or '-'} |"
        )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"machine": machine, "rows": rows, "provenance": provenance()}, f, indent=1)


if __name__ == "__main__":
    main()
