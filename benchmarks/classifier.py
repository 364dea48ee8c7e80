"""Classifier (q_phi) training speed on the CPU, and whether the fast path keeps the fitness ranking.

    python benchmarks/classifier.py                          # timing table + ranking agreement
    python benchmarks/classifier.py --only timing --bodies 1500 --reps 3
    python benchmarks/classifier.py --only ranking --rank-bodies 240 --rank-seeds 0 1 2

Timing: a buffer of `--bodies` sampled 2d bodies x `--episodes` episodes (synthetic final states;
timing does not depend on their values), Jmax 9, F = feature_dim + 6. Each variant trains whole
epochs through `tame_warp.classifier.Trainer.train` (batch 128); the variants run round-robin, `--reps`
times, and the table gives the median seconds per epoch (the CPU is shared, so medians).

Ranking: a buffer of `--rank-bodies` random bodies with REAL rollouts (native MuJoCo, cached in
`--cache`); fp32 and each fast variant train from the same init, on the same data with the same
noise draws, for `--rank-epochs` epochs; the fitness of every body (same evaluation noise) is
compared: Spearman rank correlation, top-k overlap. Reference rows: fp32 vs fp32 (same seed:
determinism) and fp32 vs fp32 with another training-noise seed (the ranking noise that TAME lives
with anyway).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from tame_warp import classifier as C
from tame_warp.experiment import provenance_line
from tame_warp.fitness import fitness
from tame_warp.morphology import line_graph, sample
from tame_warp.scenarios import load_scenario


# ---- data ----------------------------------------------------------------------------------
def synthetic_buffer(sc, n_bodies: int, episodes: int, seed: int = 0) -> C.ClassifierBuffer:
    rng = np.random.default_rng(seed)
    buf = C.ClassifierBuffer(sc)
    for i in range(n_bodies):
        b = sample(sc, rng)
        lab = rng.integers(0, 4, size=(episodes, b.num_joints))
        st = rng.normal(0, 0.5, size=(episodes, b.num_nodes, 3)).astype(np.float32)
        gain = rng.uniform(0.0, 0.3)
        for j, node in enumerate(b.joint_nodes()):  # a graded label signal: some bodies are "fit"
            st[:, node, 0] += gain * np.where(lab[:, j] % 2 == 0, 1.0, -1.0)
            st[:, node, 2] += gain * np.where(lab[:, j] // 2 == 0, 1.0, -1.0)
        buf.add_body(i, b, sc, lab, st, np.ones(episodes, bool))
    return buf


def rollout_buffer(sc, n_bodies: int, episodes: int, seed: int, cache: str | None) -> C.ClassifierBuffer:
    if cache and os.path.exists(cache):
        buf = C.ClassifierBuffer.load(cache, sc)
        if buf.n_bodies == n_bodies and buf.n_samples == n_bodies * episodes:
            print(f"# rollouts: loaded {cache}")
            return buf
    from tame_warp.rollout import collect

    rng = np.random.default_rng(seed)
    bodies = [sample(sc, rng) for _ in range(n_bodies)]
    t0 = time.perf_counter()
    r = collect(bodies, sc, episodes, rng, backend="native", nthread=1)
    print(
        f"# rollouts: {n_bodies} bodies x {episodes} episodes in {time.perf_counter() - t0:.1f} s, {r.n_invalid} invalid"
    )
    buf = C.ClassifierBuffer(sc)
    buf.add_rollouts(list(range(n_bodies)), bodies, r)
    if cache:
        os.makedirs(os.path.dirname(cache) or ".", exist_ok=True)
        buf.save(cache)
    return buf


# ---- variants ------------------------------------------------------------------------------
class _Autocast(nn.Module):
    """fp32 model run under torch.autocast(cpu, bf16)."""

    def __init__(self, model):
        super().__init__()
        self.m = model

    def forward(self, x, adj):
        with torch.autocast("cpu", torch.bfloat16):
            return self.m(x, adj).float()


class _PureBF16(nn.Module):
    """model.to(bfloat16): bf16 weights AND bf16 Adam state, no fp32 master copy."""

    def __init__(self, model):
        super().__init__()
        self.m = model.to(torch.bfloat16)

    def forward(self, x, adj):
        return self.m(x.to(torch.bfloat16), adj.to(torch.bfloat16)).float()


@contextlib.contextmanager
def _mkldnn_bf16_matmul():
    """oneDNN implicit bf16 for fp32 matmuls (fp32 tensors, bf16 math inside the GEMM)."""
    m = torch.backends.mkldnn.matmul
    old = m.fp32_precision
    m.fp32_precision = "bf16"
    try:
        yield
    finally:
        m.fp32_precision = old


@contextlib.contextmanager
def _mkldnn_off():
    old = torch.backends.mkldnn.enabled
    torch.backends.mkldnn.enabled = False
    try:
        yield
    finally:
        torch.backends.mkldnn.enabled = old


VARIANTS = {
    # name: (config overrides, wrapper, context, threads)
    "fp32 unfused (baseline)": (dict(precision="fp32", fused=False), None, None, 2),
    "fp32 unfused, 1 thread": (dict(precision="fp32", fused=False), None, None, 1),
    "fp32 fused": (dict(precision="fp32", fused=True), None, None, 2),
    "fp32 fused, mkldnn off": (dict(precision="fp32", fused=True), None, _mkldnn_off, 2),
    "fp32 fused, oneDNN implicit bf16 matmul": (dict(precision="fp32", fused=True), None, _mkldnn_bf16_matmul, 2),
    "fp32 fused, torch.compile": (dict(precision="fp32", fused=True, compile=True), None, None, 2),
    "bf16 autocast, unfused": (dict(precision="fp32", fused=False), _Autocast, None, 2),
    "bf16 autocast, fused": (dict(precision="fp32", fused=True), _Autocast, None, 2),
    "bf16 weights (no fp32 master), fused": (dict(precision="fp32", fused=True), _PureBF16, None, 2),
    "bf16 explicit casts, unfused": (dict(precision="bf16", fused=False), None, None, 2),
    "bf16 explicit casts, fused (precision=bf16)": (dict(precision="bf16", fused=True), None, None, 2),
    "bf16 explicit casts, fused, 1 thread": (dict(precision="bf16", fused=True), None, None, 1),
    "bf16 explicit casts, fused, torch.compile": (dict(precision="bf16", fused=True, compile=True), None, None, 2),
}


def build(name, buf, seed) -> C.Trainer:
    over, wrap, _, _ = VARIANTS[name]
    cfg = C.ClassifierConfig(**over)
    model = C.make_model(buf, cfg, seed=seed)
    if wrap is not None:
        model = wrap(model)
    return C.Trainer(model, cfg)


def run_train(name, trainer, buf, epochs, gen):
    _, _, ctx, threads = VARIANTS[name]
    torch.set_num_threads(threads)
    with ctx() if ctx else contextlib.nullcontext():
        return trainer.train(buf, epochs, generator=gen)


def run_fitness(name, trainer, buf, noise_seed):
    _, _, ctx, threads = VARIANTS[name]
    torch.set_num_threads(threads)
    with ctx() if ctx else contextlib.nullcontext():
        return fitness(trainer.model, buf, noise_seed=noise_seed)


# ---- PyG reference (sparse graphs, DataLoader collation per batch) --------------------------
def pyg_epoch_seconds(buf: C.ClassifierBuffer, sc, bodies_src, max_batches: int) -> float:
    """One epoch of the PyG way (torch_geometric GraphConv + DataLoader over Data objects)."""
    from torch_geometric.data import Data
    from torch_geometric.loader import DataLoader

    torch.set_num_threads(2)
    model = C.make_model(buf, C.ClassifierConfig(precision="fp32")).to_pyg()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    data = []
    g = torch.Generator().manual_seed(0)
    idx = torch.arange(buf.n_samples)
    x_all, _, y_all, body = buf.batch(idx, g)
    for s in range(min(buf.n_samples, max_batches * 128)):
        b = int(body[s])
        J = int(buf.num_joints[b])
        ei = bodies_src[b]
        data.append(Data(x=x_all[s, :J], edge_index=ei, y=y_all[s, :J]))
    loader = DataLoader(data, batch_size=128, shuffle=True)
    t0 = time.perf_counter()
    nb = 0
    for batch in loader:
        loss = F.cross_entropy(model(batch.x, batch.edge_index), batch.y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        nb += 1
    dt = time.perf_counter() - t0
    return dt / nb * (buf.n_valid / 128)


# ---- ranking metrics -----------------------------------------------------------------------
def _ranks(a):
    order = np.argsort(a, kind="stable")
    r = np.empty(len(a))
    r[order] = np.arange(len(a))
    for v in np.unique(a):  # average ties
        m = a == v
        if m.sum() > 1:
            r[m] = r[m].mean()
    return r


def spearman(a, b) -> float:
    return float(np.corrcoef(_ranks(np.asarray(a)), _ranks(np.asarray(b)))[0, 1])


def topk(a, b, k) -> int:
    return len(set(np.argsort(-a)[:k].tolist()) & set(np.argsort(-b)[:k].tolist()))


# ---- main ----------------------------------------------------------------------------------
def timing(args, sc):
    print(f"# timing buffer: {args.bodies} bodies x {args.episodes} episodes ...", flush=True)
    t0 = time.perf_counter()
    buf = synthetic_buffer(sc, args.bodies, args.episodes)
    warm = synthetic_buffer(sc, 8, args.episodes, seed=1)
    J = buf.num_joints.double()
    print(
        f"# built in {time.perf_counter() - t0:.1f} s: {buf.n_valid} samples, Jmax {buf.jmax}, mean J {J.mean():.2f},"
        f" F {buf.input_dim()}, {int(np.ceil(buf.n_valid / 128))} batches/epoch",
        flush=True,
    )

    def wanted(n):  # a full variant name selects exactly it; anything else is a substring
        return any(v == n or (v not in VARIANTS and v in n) for v in args.variants)

    names = [n for n in VARIANTS if (not args.variants or wanted(n)) and not any(v in n for v in args.exclude)]
    trainers, setup = {}, {}
    for name in names:
        t0 = time.perf_counter()
        t = build(name, buf, seed=0)
        run_train(name, t, warm, 1, 0)  # warm-up (oneDNN primitive creation, compile)
        run_train(name, t, warm, 1, 0)
        setup[name] = time.perf_counter() - t0
        trainers[name] = t
        print(f"#   warm-up {name}: {setup[name]:.1f} s", flush=True)
    times = {n: [] for n in names}
    cpu = {n: [] for n in names}
    evals = {n: [] for n in names}
    for rep in range(args.reps):
        for name in names:
            c0 = time.process_time()
            st = run_train(name, trainers[name], buf, 1, rep)
            cpu[name].append(time.process_time() - c0)
            times[name].append(st.seconds)
            t0 = time.perf_counter()
            run_fitness(name, trainers[name], buf, 0)
            evals[name].append(time.perf_counter() - t0)
        print(
            f"#   rep {rep} (load {os.getloadavg()[0]:.2f}): " + ", ".join(f"{times[n][-1]:.2f}" for n in names),
            flush=True,
        )
    base = statistics.median(times[names[0]])
    print()
    print(
        f"| variant | s / epoch (median of {args.reps}) | min | CPU s / epoch (min) | samples/s (median) | speed-up |"
        " fitness eval s | warm-up s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for n in names:
        med = statistics.median(times[n])
        print(
            f"| {n} | {med:.2f} | {min(times[n]):.2f} | {min(cpu[n]):.2f} | {buf.n_valid / med:,.0f} | {base / med:.2f}x |"
            f" {statistics.median(evals[n]):.2f} | {setup[n]:.1f} |"
        )
    if args.pyg:
        ei = []
        from tame_warp.morphology import sample as _s  # rebuild the same bodies for their edge lists

        rng = np.random.default_rng(0)
        for _ in range(args.bodies):
            b = _s(sc, rng)
            rng.integers(0, 4, size=(args.episodes, b.num_joints))
            rng.normal(0, 0.5, size=(args.episodes, b.num_nodes, 3))
            rng.uniform(0.0, 0.3)
            ei.append(torch.from_numpy(line_graph(b, sc)[1]))
        sec = pyg_epoch_seconds(buf, sc, ei, max_batches=40)
        print(
            f"| PyG GraphConv + DataLoader (sparse, collation per batch; 40 batches, scaled) | {sec:.2f} | | | "
            f"{buf.n_valid / sec:,.0f} | {base / sec:.2f}x | | |"
        )


def _set_precision(trainer, precision):
    inner = getattr(trainer.model, "m", trainer.model)  # a wrapper variant's model is its .m
    old = inner.precision
    inner.precision = precision
    return old


def ranking(args, sc):
    buf = rollout_buffer(sc, args.rank_bodies, args.episodes, seed=123, cache=args.cache)
    print(
        f"# ranking buffer: {buf.n_bodies} bodies, {buf.n_valid} valid samples, {args.rank_epochs} epochs,"
        f" seeds {args.rank_seeds}",
        flush=True,
    )
    ks = [int(k) for k in args.topk]
    rows = []

    def row(label, seed, ref, other, acc=float("nan")):
        rows.append(
            (
                label,
                seed,
                spearman(ref, other),
                [topk(ref, other, k) for k in ks],
                float(np.max(np.abs(ref - other))),
                acc,
            )
        )

    for seed in args.rank_seeds:
        gen, ev = 1000 + seed, 7 + seed
        base = build("fp32 fused", buf, seed=seed)
        st = run_train("fp32 fused", base, buf, args.rank_epochs, gen)
        f_ref = run_fitness("fp32 fused", base, buf, ev).fitness
        # references: what changes the ranking anyway
        if "determinism" in args.refs:
            again = build("fp32 fused", buf, seed=seed)
            run_train("fp32 fused", again, buf, args.rank_epochs, gen)
            row(
                "ref: fp32 again, same seeds (determinism)",
                seed,
                f_ref,
                run_fitness("fp32 fused", again, buf, ev).fitness,
                st.last_epoch_accuracy,
            )
        if "evalnoise" in args.refs:
            row(
                "ref: same fp32 model, other evaluation-noise seed",
                seed,
                f_ref,
                run_fitness("fp32 fused", base, buf, ev + 100).fitness,
            )
        if "unfused" in args.refs:
            unf = build("fp32 unfused (baseline)", buf, seed=seed)
            su = run_train("fp32 unfused (baseline)", unf, buf, args.rank_epochs, gen)
            row(
                "ref: fp32 unfused (same math, other rounding order)",
                seed,
                f_ref,
                run_fitness("fp32 unfused (baseline)", unf, buf, ev).fitness,
                su.last_epoch_accuracy,
            )
        if "seed" in args.refs:
            other = build("fp32 fused", buf, seed=seed)
            so = run_train("fp32 fused", other, buf, args.rank_epochs, gen + 5000)
            row(
                "ref: fp32, other training-noise seed",
                seed,
                f_ref,
                run_fitness("fp32 fused", other, buf, ev).fitness,
                so.last_epoch_accuracy,
            )
        if "evalbf16" in args.refs:
            _set_precision(base, "bf16")  # evaluation precision alone
            row(
                "fp32-trained model, bf16 fitness evaluation",
                seed,
                f_ref,
                run_fitness("fp32 fused", base, buf, ev).fitness,
            )
            _set_precision(base, "fp32")
        for name in args.rank_variants:
            m = build(name, buf, seed=seed)
            sv = run_train(name, m, buf, args.rank_epochs, gen)
            row(name, seed, f_ref, run_fitness(name, m, buf, ev).fitness, sv.last_epoch_accuracy)
        print(
            f"#   seed {seed} done; fp32 fitness range [{f_ref.min():.3f}, {f_ref.max():.3f}],"
            f" last-epoch train acc {st.last_epoch_accuracy:.3f}",
            flush=True,
        )
    print()
    print(
        "| vs fp32 fused (same init, data, noise unless stated) | seed | Spearman | "
        + " | ".join(f"top-{k} overlap" for k in ks)
        + " | max abs fitness diff | last-epoch train acc |"
    )
    print("|---|---|---|" + "---|" * len(ks) + "---|---|")
    for name, seed, rho, tk, mx, ac in rows:
        acs = "" if np.isnan(ac) else f"{ac:.3f}"
        print(
            f"| {name} | {seed} | {rho:.4f} | "
            + " | ".join(f"{t}/{k}" for t, k in zip(tk, ks))
            + f" | {mx:.4f} | {acs} |"
        )
    print()
    print("| mean over seeds | Spearman | " + " | ".join(f"top-{k}" for k in ks) + " |")
    print("|---|---|" + "---|" * len(ks))
    for name in dict.fromkeys(r[0] for r in rows):
        sel = [r for r in rows if r[0] == name]
        print(
            f"| {name} | {np.mean([r[2] for r in sel]):.4f} (min {min(r[2] for r in sel):.4f}) | "
            + " | ".join(f"{np.mean([r[3][i] for r in sel]):.1f}/{k}" for i, k in enumerate(ks))
            + " |"
        )


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="2d")
    p.add_argument("--only", choices=["timing", "ranking"], default=None)
    p.add_argument("--bodies", type=int, default=1500)
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--variants", nargs="*", default=None, help="substrings of variant names to time (default all)")
    p.add_argument("--exclude", nargs="*", default=[], help="substrings of variant names to skip")
    p.add_argument("--pyg", action="store_true", help="also time the PyG sparse DataLoader way (slow)")
    p.add_argument("--rank-bodies", type=int, default=240)
    p.add_argument("--rank-epochs", type=int, default=15)
    p.add_argument("--rank-seeds", type=int, nargs="*", default=[0, 1, 2])
    p.add_argument(
        "--rank-variants",
        nargs="*",
        default=[
            "bf16 explicit casts, fused (precision=bf16)",
            "fp32 fused, oneDNN implicit bf16 matmul",
            "bf16 weights (no fp32 master), fused",
        ],
    )
    p.add_argument(
        "--refs",
        nargs="*",
        default=["determinism", "evalnoise", "unfused", "seed", "evalbf16"],
        help="reference rows: determinism evalnoise unfused seed evalbf16",
    )
    p.add_argument("--topk", nargs="*", default=[6, 24])
    p.add_argument("--cache", default="runs/bench_classifier_rollouts.pt")
    args = p.parse_args()
    print(provenance_line(), flush=True)
    sc = load_scenario(args.scenario)
    print(
        f"# torch {torch.__version__}, {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs,"
        f" AMX {torch.cpu._is_amx_tile_supported()}, avx512-bf16 {torch.cpu._is_avx512_bf16_supported()},"
        f" scenario {args.scenario}"
    )
    if args.only in (None, "timing"):
        timing(args, sc)
    if args.only in (None, "ranking"):
        ranking(args, sc)


if __name__ == "__main__":
    main()
