"""Where a packed q_phi epoch's time goes on this CPU, beyond the matrix products.

    python benchmarks/classifier_overhead.py [--buffer collapsed] [--bodies 1464] [--reps 6] [--json FILE]

One torch thread, one buffer of `classifier_packed.make_buffer` (collapsed: the joint counts of
the release's final 2d population). Each row is one pass over the same 366 batches of 128
samples, timed `--reps` times round-robin (min and median):

- train: `Trainer.train` for one epoch, everything (shuffle, batch assembly with fresh noise,
  the step, the running sums);
- assemble: `ClassifierBuffer.batch(..., packed=True)` alone for every batch;
- autograd step: forward, cross entropy, backward and fused Adam on batches assembled beforehand;
- manual step: the same step with the backward written out by hand (no autograd graph; the same
  17 products, checked against autograd's gradients before timing);
- forward: the forward alone (no grad);
- floor: `classifier_packed.matmul_floor`, the products alone on preallocated matrices.

What it answers: how much of the gap between `train` and the floor any rewrite of the step
could close (the manual step is the step without autograd's bookkeeping).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import torch
import torch.nn.functional as F
from classifier_packed import make_buffer, matmul_floor

from tame_warp import classifier as C
from tame_warp.classifier.config import IGNORE_INDEX
from tame_warp.classifier.models import EdgeOperator
from tame_warp.experiment import provenance
from tame_warp.scenarios import load_scenario


def manual_step(model, optimizer, x: torch.Tensor, edges, labels: torch.Tensor) -> None:
    """One Adam step of the default `GraphClassifier` (3 x GraphConv, sum, fused layers: the first
    concatenates [x, Ax], the square ones aggregate after transforming) with gradients by hand."""
    op = EdgeOperator.of(edges, edges.weight)
    first, *square = model.convs
    w1 = torch.cat([first.lin_root.weight, first.lin_rel.weight], 1)
    x1 = torch.cat([x, torch.sparse.mm(op.a, x)], 1)
    hs = [torch.addmm(first.lin_rel.bias, x1, w1.t()).relu_()]
    for c in square:
        z = torch.addmm(c.lin_rel.bias, hs[-1], c.lin_root.weight.t())
        z += torch.sparse.mm(op.a, torch.mm(hs[-1], c.lin_rel.weight.t()))
        hs.append(z.relu_())
    logits = torch.addmm(model.head.bias, hs[-1], model.head.weight.t())
    labelled = labels != IGNORE_INDEX
    g = torch.softmax(logits, 1)  # d(mean cross entropy)/d logits over the labelled rows
    g[labelled, labels[labelled]] -= 1.0
    g *= labelled[:, None] / labelled.sum()
    model.head.weight.grad, model.head.bias.grad = torch.mm(g.t(), hs[-1]), g.sum(0)
    gh = torch.mm(g, model.head.weight)
    for k in range(len(square), 0, -1):
        c, h, below = square[k - 1], hs[k], hs[k - 1]
        gz = torch.ops.aten.threshold_backward(gh, h, 0)
        u = torch.sparse.mm(op.at, gz)
        c.lin_root.weight.grad, c.lin_rel.bias.grad = torch.mm(gz.t(), below), gz.sum(0)
        c.lin_rel.weight.grad = torch.mm(u.t(), below)
        gh = torch.mm(gz, c.lin_root.weight) + torch.mm(u, c.lin_rel.weight)
    gz = torch.ops.aten.threshold_backward(gh, hs[0], 0)
    gw = torch.mm(gz.t(), x1)
    d = x.shape[1]
    first.lin_root.weight.grad, first.lin_rel.weight.grad = gw[:, :d], gw[:, d:]
    first.lin_rel.bias.grad = gz.sum(0)
    optimizer.step()


def autograd_step(model, optimizer, x, edges, labels) -> None:
    optimizer.zero_grad(set_to_none=True)
    F.cross_entropy(model(x, edges), labels, ignore_index=IGNORE_INDEX).backward()
    optimizer.step()


def gradient_gap(model, batch) -> float:
    """Largest relative difference of the hand-written gradients from autograd's (no step taken)."""
    x, edges, labels, _ = batch
    F.cross_entropy(model(x, edges), labels, ignore_index=IGNORE_INDEX).backward()
    ref = [p.grad.clone() for p in model.parameters()]

    class NoStep:
        def step(self) -> None:
            pass

    with torch.no_grad():
        manual_step(model, NoStep(), x, edges, labels)
    gap = max(float((a - p.grad).abs().max() / a.abs().max()) for a, p in zip(ref, model.parameters()))
    model.zero_grad(set_to_none=True)
    return gap


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--buffer", default="collapsed", choices=["collapsed", "random"])
    ap.add_argument("--bodies", type=int, default=1464)
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--reps", type=int, default=6)
    ap.add_argument("--json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    buf, _ = make_buffer(load_scenario("2d"), a.buffer, a.bodies, a.episodes)
    trainer = C.Trainer.fresh(buf, C.ClassifierConfig(layout="packed", precision="fp32"), seed=0)
    model, opt = trainer.model, trainer.optimizer
    gen = torch.Generator().manual_seed(0)
    valid = buf.valid_indices()
    perm = valid[torch.randperm(valid.shape[0], generator=gen)]
    idx = [perm[lo : lo + 128] for lo in range(0, valid.shape[0] - 127, 128)]
    batches = [buf.batch(i, gen, packed=True) for i in idx]
    gap = gradient_gap(model, batches[0])
    floor, _ = matmul_floor(buf)

    def over_batches(step, grad: bool):
        def run() -> None:
            with torch.set_grad_enabled(grad):
                for x, e, y, _ in batches:
                    step(model, opt, x, e, y)

        return run

    def forward() -> None:
        with torch.no_grad():
            for x, e, _, _ in batches:
                model(x, e)

    rows = {
        "train": lambda: trainer.train(buf, 1, generator=0),
        "assemble": lambda: [buf.batch(i, gen, packed=True) for i in idx],
        "autograd step": over_batches(autograd_step, True),
        "manual step": over_batches(manual_step, False),
        "forward": forward,
        "floor": floor,
    }
    for fn in rows.values():  # warm-up: allocator, Adam state
        fn()
    times: dict[str, list[float]] = {k: [] for k in rows}
    for _ in range(a.reps):
        for name, fn in rows.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}, fp32"
    out = {
        "machine": machine,
        "buffer": a.buffer,
        "samples": int(valid.shape[0]),
        "batches": len(idx),
        "manual_gradient_max_rel_gap": gap,
        "seconds": {k: {"min": round(min(v), 3), "median": round(statistics.median(v), 3)} for k, v in times.items()},
    }
    print(f"machine: {machine}; {a.buffer} buffer, {len(idx)} batches of 128; manual gradients within {gap:.1e}")
    print("| pass | min s | median s | median / floor |")
    print("|---|---|---|---|")
    f = statistics.median(times["floor"])
    for k, v in out["seconds"].items():
        print(f"| {k} | {v['min']} | {v['median']} | {v['median'] / f:.2f} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({**out, "provenance": provenance()}, fh, indent=1)


if __name__ == "__main__":
    main()
