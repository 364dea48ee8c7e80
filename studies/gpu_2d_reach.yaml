# Full-budget 2d and reach columns of Table 1 on one GPU (docs/results.md): the paper's
# generations, population, episodes and PPO budgets; runs_per_gpu runs share the GPU.
out: studies/gpu_2d_reach
scenarios: [reach, 2d]
algos: [tame, tamr, random, human]
seeds: 3
eval: {envs: 64}         # 512 would count no 1000-step episode at 500k steps (eval.envs refuses it)
device: cuda
cpus_per_run: 1
runs_per_gpu: 16     # measured best under CUDA MPS (docs/benchmarks.md); studies/gpu_study.sh MPS=1
