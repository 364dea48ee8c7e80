#!/usr/bin/env bash
# The GPU half of docs/benchmarks.md "Rollouts": mjwarp at 32/256/1024 episodes and the native
# C rollout on the same machine's cores, in one run (run on the device machine after device_env.sh).
set -u
out=${OUT:-/tmp}
python3 benchmarks/rollouts.py --scenarios 2d --backends mjwarp --episodes 1024 256 32 --generations 3 \
  --json "$out/gpu_2d_mjwarp.json" 2>&1 | grep -v "^Module"
python3 benchmarks/rollouts.py --scenarios 2d --backends native --episodes 1024 32 --generations 2 \
  --json "$out/gpu_2d_native.json" 2>&1 | grep -v "^Module"
# a new process with the kernel cache now warm: time to first generation without compiling
python3 benchmarks/rollouts.py --scenarios 2d --backends mjwarp --episodes 32 --generations 1 \
  --json "$out/gpu_2d_warm_cache.json" 2>&1 | grep "^|"
nvidia-smi --query-gpu=name --format=csv,noheader
