#!/usr/bin/env bash
# What an NGE-like generation costs on one GPU (docs/benchmarks.md, "NGE on the GPU"): NGE runs of
# a small population P for G generations (a generation's cost is P bodies' fine-tunings, each of
# the paper's env steps, so per body it is the paper's run's): one reach run alone (it pays Warp's
# compilation); a reach and a 2d run of the paper's population 24 with WORKERS (12) fine-tuning
# processes (nge.workers; WORKERS=1 skips them); K runs at once under CUDA MPS (half reach, half
# 2d, one CPU core each, as a study's runs); then a reach and a 2d run alone. Every body's env is padded to one model shape
# (nge.fixed_sizes, null = on CUDA).
#
#   OUT=<dir> bash benchmarks/nge_gpu.sh [K] [P] [G]        (defaults 16 4 3)
#   run under `timeout` to bound a device call: whatever generations finished are kept
#
# In $OUT/nge_gpu: one run directory per run (generations.jsonl: seconds, sim_seconds,
# policy_seconds, train_seconds, setup_seconds per generation), <run>.log, smi.csv (GPU
# utilisation every 5 s), phases.txt (the wall seconds of each phase). Summarise with
# `python benchmarks/nge_gpu_summary.py <dir>/nge_gpu`.
# A dry run on a CPU: DEVICE=cpu MPS=0 OUT=/tmp/x bash benchmarks/nge_gpu.sh 2 2 2
set -uo pipefail
K=${1:-16}
P=${2:-4}
G=${3:-3}
[[ $K =~ ^[0-9]+$ && $K -ge 1 ]] || { echo "error: K: '$K' must be a whole number >= 1" >&2; exit 2; }
[[ $P =~ ^[0-9]+$ && $P -ge 2 ]] || { echo "error: P: '$P' must be a whole number >= 2" >&2; exit 2; }
[[ $G =~ ^[0-9]+$ && $G -ge 1 ]] || { echo "error: G: '$G' must be a whole number >= 1" >&2; exit 2; }
[ -n "${OUT:-}" ] || { echo "error: OUT: the output folder must be set" >&2; exit 2; }
py=${PYTHON:-python3}
dev=${DEVICE:-cuda:0}
out=$OUT/nge_gpu
mkdir -p "$out"
smi=
cleanup() {
    [ -n "$smi" ] && kill "$smi" 2>/dev/null
    [ "${MPS:-1}" = 1 ] && (echo quit | nvidia-cuda-mps-control >/dev/null 2>&1)
}
trap cleanup EXIT
if [ "${MPS:-1}" = 1 ]; then
    export CUDA_MPS_PIPE_DIRECTORY=${CUDA_MPS_PIPE_DIRECTORY:-/tmp/mps_pipe} CUDA_MPS_LOG_DIRECTORY=${CUDA_MPS_LOG_DIRECTORY:-/tmp/mps_log}
    mkdir -p "$CUDA_MPS_PIPE_DIRECTORY" "$CUDA_MPS_LOG_DIRECTORY"
    echo get_server_list | nvidia-cuda-mps-control >/dev/null 2>&1 || nvidia-cuda-mps-control -d \
        || { echo "error: MPS: nvidia-cuda-mps-control -d failed (run with MPS=0)" >&2; exit 2; }
fi
if command -v nvidia-smi >/dev/null; then
    nvidia-smi --query-gpu=timestamp,utilization.gpu,memory.used --format=csv -l 5 > "$out/smi.csv" 2>/dev/null &
    smi=$!
fi
run() {  # run <name> <scenario> <seed> <cores> [key=value ...]: the run's keys after the defaults
    local name=$1 scenario=$2 seed=$3 on=$4
    shift 4
    taskset -c "$on" "$py" -m tame_warp.evolve "scenario=$scenario" "seed=$seed" algo=nge "population=$P" \
        "generations=$G" "device=$dev" threads=1 progress=false "out=$out/$name" "$@" > "$out/$name.log" 2>&1
    echo "$name rc=$?" >> "$out/phases.txt"
}
phase() {  # phase <name> <t0>
    echo "$1 $(( $(date +%s) - $2 )) s" >> "$out/phases.txt"
}
# the cores before OMP_NUM_THREADS is set: GNU nproc reports OMP_NUM_THREADS when it is set (the
# probe of 2026-12-22 pinned all its packed runs to core 0 that way)
cores=$(nproc --all)
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
# the command line and the code's commit first (benchmarks/README.md)
"$py" -c 'import json, sys; from tame_warp.experiment import provenance; print(json.dumps({"provenance": provenance(sys.argv[1:], "bash")}))' \
    "$0" "$@" >> "$out/phases.txt"
echo "cores $cores (packed run i on core i mod $cores), K $K, P $P, G $G, workers ${WORKERS:-12}" >> "$out/phases.txt"
# right after the first run (which compiles): one run of the paper's population whose 24 bodies
# fine-tune in $WORKERS processes (nge.workers) on all cores, reach then 2d; then the packed runs;
# a call cut short keeps what finished. The warm runs alone at the end give the packing factor.
t=$(date +%s); run alone-reach-cold reach 0 0; phase "alone reach (cold)" "$t"
W=${WORKERS:-12}
if [ "$W" -gt 1 ]; then
    for sc in reach 2d; do
        t=$(date +%s); run "workers$W-$sc" "$sc" 0 "0-$((cores - 1))" population=24 "nge.workers=$W" "threads=$W"
        phase "workers $W $sc (population 24)" "$t"
    done
fi
t=$(date +%s)
pids=()
for i in $(seq 0 $((K - 1))); do  # half reach, half 2d, one core each
    if [ $((i % 2)) = 0 ]; then sc=reach; else sc=2d; fi
    run "packed-$sc-$i" "$sc" $((10 + i)) $((i % cores)) &
    pids+=($!)
done
wait "${pids[@]}"
phase "packed x$K" "$t"
t=$(date +%s); run alone-reach reach 1 0; phase "alone reach" "$t"
t=$(date +%s); run alone-2d 2d 0 0; phase "alone 2d" "$t"
cat "$out/phases.txt"
