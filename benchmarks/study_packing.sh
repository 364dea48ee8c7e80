#!/usr/bin/env bash
# How many study runs share one GPU best (docs/benchmarks.md, "Packing study runs on one GPU"): for
# k in $KS, run k identical-size runs (2d TAME, the paper's population 24 and 32 episodes, $GENS
# generations, then PPO on the forward task for $STEPS steps at $ENVS envs, default 32 so that
# episodes count) at once with runs_per_gpu = k, and time the grid: runs per hour = k / wall time,
# and each run's evolution and evaluation seconds. A first k = 1 grid warms Warp's kernel cache.
# Usage (GPU machine with Ray, after benchmarks/device_env.sh): bash benchmarks/study_packing.sh [OUT_DIR]
# ALGO=human times evaluations alone (the body is the scenario's predefined one; TASKS, STEPS, ENVS
# set the PPO budget), the default ALGO=tame evolutions with a short evaluation.
# A dry run of the script on a CPU: DEVICE=cpu GENS=1 STEPS=4096 KS="1 2" CPUS=1 ENVS=2 bash benchmarks/study_packing.sh
set -uo pipefail
OUT=${1:-/tmp/packing}
GENS=${GENS:-3}
STEPS=${STEPS:-100000}
KS=${KS:-"1 2 4 8"}
WARM=${WARM:-1}   # 0: the Warp kernel cache is already warm (an earlier call on this machine)
CPUS=${CPUS:-2}
MPS=${MPS:-0}     # 1: under CUDA MPS (a control daemon for this script, stopped at its end)
mkdir -p "$OUT"
if [ "$MPS" = 1 ]; then
  export CUDA_MPS_PIPE_DIRECTORY=${CUDA_MPS_PIPE_DIRECTORY:-/tmp/mps_pipe} CUDA_MPS_LOG_DIRECTORY=${CUDA_MPS_LOG_DIRECTORY:-/tmp/mps_log}
  mkdir -p "$CUDA_MPS_PIPE_DIRECTORY" "$CUDA_MPS_LOG_DIRECTORY"
  nvidia-cuda-mps-control -d || { echo "error: MPS: nvidia-cuda-mps-control -d failed" >&2; exit 2; }
  trap 'echo quit | nvidia-cuda-mps-control' EXIT
fi
# the command line and the code's commit first (benchmarks/README.md)
python3 -c 'import json, sys; from tame_warp.experiment import provenance; print(json.dumps({"provenance": provenance(sys.argv[1:], "bash")}))' \
  "$0" "$@" >> "$OUT/packing.jsonl"
grid() {  # grid <name> <k>
  cat > "/tmp/pack_$1.yaml" <<EOF
out: /tmp/pack_$1
scenarios: [2d]
algos: [${ALGO:-tame}]
seeds: $2
evolve: {generations: $GENS}
eval: {tasks: [${TASKS:-forward}], steps: $STEPS, envs: ${ENVS:-32}}
device: ${DEVICE:-cuda}
cpus_per_run: $CPUS
runs_per_gpu: $2
EOF
  rm -rf "/tmp/pack_$1"
  # GPU utilisation and memory every 0.5 s while the grid runs (no nvidia-smi: no samples)
  nvidia-smi --query-gpu=utilization.gpu,memory.used --format=csv,noheader,nounits -lms 500 \
    > "/tmp/pack_$1.smi" 2>/dev/null &
  local smi=$!
  local t0=$(date +%s.%N)
  python3 -m tame_warp.study "/tmp/pack_$1.yaml" > "$OUT/pack_$1.log" 2>&1
  local rc=$?
  local t1=$(date +%s.%N)
  kill $smi 2>/dev/null
  python3 - "$1" "$2" "$t0" "$t1" "$rc" "$MPS" <<'PY' | tee -a "$OUT/packing.jsonl"
import json, sys, glob
name, k, t0, t1, rc = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
mps = sys.argv[6] == "1"
wall = t1 - t0
smi = []
for line in open(f"/tmp/pack_{name}.smi"):
    try:
        smi.append([float(x) for x in line.split(",")])
    except ValueError:
        pass
util = sorted(u for u, _ in smi)
runs = []
for d in sorted(glob.glob(f"/tmp/pack_{name}/runs/*/")):
    gens = glob.glob(d + "generations.jsonl")  # none for a human cell: evaluation only
    rows = [json.loads(x) for x in open(gens[0])] if gens else []
    ev = json.load(open(d + "eval/eval.json")) if rc == 0 else {}
    runs.append({"evolve_s": sum(r["seconds"] + r.get("initial_sim_seconds", 0) for r in rows),
                 "eval_s": sum(t["seconds"] for t in ev.get("tasks", {}).values()), "score": ev.get("score")})
print(json.dumps({"grid": name, "k": k, "mps": mps, "rc": rc, "wall_s": round(wall, 1), "runs_per_hour": round(3600 * k / wall, 1)
                  if rc == 0 else None,
                  "gpu_util_mean": round(sum(util) / len(util), 1) if util else None,
                  "gpu_util_p90": util[int(0.9 * (len(util) - 1))] if util else None,
                  "gpu_mem_max_mib": max(m for _, m in smi) if smi else None, "runs": runs}))
PY
}
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
[ "$WARM" = 1 ] && grid warm 1
tag=""; [ "${ALGO:-tame}" != tame ] && tag="${ALGO}_"
for k in $KS; do grid "${tag}k$k" "$k"; done
