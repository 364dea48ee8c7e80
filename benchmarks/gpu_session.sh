#!/usr/bin/env bash
# The GPU measurements of docs/benchmarks.md, in stages that each fit one 10-minute device call
# (run after the four wheel calls of shared/device/README.md and `. benchmarks/device_env.sh`).
#   bash benchmarks/gpu_session.sh checks     # CUDA-only tests: graphed classifier, kernels on cuda:0
#   bash benchmarks/gpu_session.sh rollouts   # issue 3: mjwarp vs native on this machine, one run
#   bash benchmarks/gpu_session.sh evaluate   # PPO throughput at 64..4096 envs, the 2d protocol time
#   bash benchmarks/gpu_session.sh evolve     # the full 2d TAME run on the GPU (resumes if cut off)
#   SCENARIO=3d bash benchmarks/gpu_session.sh phases  # a full TAME run profiled phase by phase (run_phases.py)
#   bash benchmarks/gpu_session.sh terrain    # a generation's rollouts, box columns vs height field (2d, 3d)
#   bash benchmarks/gpu_session.sh classifier # a 2d generation's q_phi training (15 epochs) and scoring, 1,500 bodies
#   PARITY="3d" bash benchmarks/gpu_session.sh parity  # issue 23: SPEC 9 parity, mjwarp on cuda:0 vs native (16 cores)
#   PARITY="2d,3d" FLAT=1 bash benchmarks/gpu_session.sh parity  # the same on flat ground
set -u
out=${OUT:-/tmp}
stage=${1:?stage}
case "$stage" in
  checks)
    # pytest imports tame_warp from the tree (its rootdir), which needs the two links an install makes
    ln -sfn ../kernels tame_warp/kernels && ln -sfn ../scenarios tame_warp/scenarios_data
    PYTHONPATH=/tmp/site:$PWD timeout 240 python3 -m pytest -q -p no:cacheprovider tests/test_classifier.py -k cuda 2>&1 | tail -5
    ;;
  rollouts)
    bash benchmarks/gpu_rollouts.sh 2>&1 | tail -40
    ;;
  terrain)
    timeout "${TERRAIN_LIMIT:-540}" python3 benchmarks/rollouts.py --scenarios 2d 3d --forms boxes hfield \
      --backends ${BACKENDS:-mjwarp native} --episodes 32 --generations 3 --json "$out/gpu_terrain_forms.json" 2>&1 \
      | grep -v "^Module\|^Warp" | tail -14
    ;;
  classifier)
    timeout "${CLASSIFIER_LIMIT:-300}" python3 benchmarks/classifier_packed.py --device cuda:0 --epochs 15 --threads 1 \
      --bodies 1500 --reps 3 --no-pyg --json "$out/gpu_classifier_generation.json" 2>&1 | tail -8
    ;;
  parity)
    flat=""; tag=columns; [ -n "${FLAT:-}" ] && flat="--flat" && tag=flat
    # the rollout sets are kept in /tmp/parity_cache (it survives between calls on a warm machine)
    # and brought back, so a call cut off at its limit resumes with the sets it had made
    mkdir -p /tmp/parity_cache
    timeout "${PARITY_LIMIT:-560}" python3 benchmarks/parity.py --bodies 216 --episodes 8 --scenarios "${PARITY:-3d}" \
      --device cuda:0 $flat --cache /tmp/parity_cache --out "$out/gpu_parity_spec9_${tag}_${PARITY:-3d}.json" 2>&1 \
      | grep -v "^Module\|^Warp" | tail -6
    mkdir -p "$out/parity_cache" && cp /tmp/parity_cache/*.pkl "$out/parity_cache/" 2>/dev/null
    ;;
  evaluate)
    timeout 300 python3 benchmarks/evaluate.py --envs 64 1024 4096 --device cuda:0 --iterations 20 \
      --protocol --json "$out/gpu_evaluate.json" 2>&1 | grep -v "^Module\|^Warp" | tail -20
    ;;
  evolve)
    dir=/tmp/gpu_run2d
    extra=""; [ -f "$dir/checkpoint.pt" ] && extra="resume=true"
    # -P: without it `-m` puts the repository root first on sys.path, and the tree's tame_warp/
    # (no kernels/ inside) shadows the package device_env.sh laid out
    SECONDS=0; timeout "${EVOLVE_LIMIT:-540}" python3 -P -m tame_warp.evolve scenario=2d device=cuda:0 out=$dir \
      progress=false $extra 2>&1 | grep -v "^Module\|^Warp" | grep -E "generation|best|error|Traceback" | tail -12; echo "wall $SECONDS s"
    cp "$dir"/generations.jsonl "$dir"/config.yaml "$out"/ 2>/dev/null
    python3 - "$dir" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1] + "/generations.jsonl")]
tot = sum(r["seconds"] for r in rows); sim = sum(r["sim_seconds"] for r in rows); tr = sum(r.get("train_seconds") or 0 for r in rows)
print(f"generations {len(rows)}: {tot:.1f} s (sim {sim:.1f}, train {tr:.1f}); top5 {rows[0]['top5_mean_fitness']:.3f} -> {rows[-1]['top5_mean_fitness']:.3f}")
PY
    ;;
  phases)
    sc=${SCENARIO:-2d}; rm -rf "/tmp/phases_$sc"
    # SIGINT at the limit: run_phases keeps the finished generations' phases
    timeout -s INT "${PHASES_LIMIT:-560}" python3 benchmarks/run_phases.py --json "$out/gpu_run_phases_$sc.json" -- \
      scenario=$sc device=cuda:0 out=/tmp/phases_$sc progress=false ${WORDS:-} 2>&1 | grep -v "^Module\|^Warp" | tail -24
    cp "/tmp/phases_$sc/generations.jsonl" "$out/gpu_run_phases_${sc}_generations.jsonl" 2>/dev/null
    ;;
esac
nvidia-smi --query-gpu=name --format=csv,noheader
