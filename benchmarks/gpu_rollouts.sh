#!/usr/bin/env bash
# The GPU half of docs/benchmarks.md "Rollouts": mjwarp and the native C rollout on the same
# machine's cores, in one run (run on the device machine after device_env.sh).
#   bash benchmarks/gpu_rollouts.sh            # full: 1024/256/32 episodes, warm-cache restart
#   bash benchmarks/gpu_rollouts.sh quick      # 1024 episodes only (short device budgets)
set -u
out=${OUT:-/tmp}
if [ "${1:-full}" = quick ]; then eps_w="1024"; eps_n="1024"; gens=2; else eps_w="1024 256 32"; eps_n="1024 32"; gens=3; fi
python3 benchmarks/rollouts.py --scenarios 2d --backends mjwarp --episodes $eps_w --generations $gens \
  --json "$out/gpu_2d_mjwarp.json" 2>&1 | grep -v "^Module"
python3 benchmarks/rollouts.py --scenarios 2d --backends native --episodes $eps_n --generations 2 \
  --json "$out/gpu_2d_native.json" 2>&1 | grep -v "^Module"
if [ "${1:-full}" != quick ]; then
  # a new process with the kernel cache now warm: time to first generation without compiling
  python3 benchmarks/rollouts.py --scenarios 2d --backends mjwarp --episodes 32 --generations 1 \
    --json "$out/gpu_2d_warm_cache.json" 2>&1 | grep "^|"
fi
nvidia-smi --query-gpu=name --format=csv,noheader
