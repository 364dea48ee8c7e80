# The reach column of Table 1 at the paper's budgets (60 generations, 24 x 32 episodes, 1M PPO
# steps) on one GPU: reach's rules are unchanged by SPEC 9, so these cells can run before the
# locomotion and push ones. Resumable across device calls (studies/gpu_study.sh); the record is
# studies/record/gpu_reach.
out: studies/gpu_reach
scenarios: [reach]
algos: [tame, tamr, random, human]
seeds: 3
eval: {envs: 512}
device: cuda
cpus_per_run: 1
runs_per_gpu: 16     # measured best under CUDA MPS (docs/benchmarks.md); studies/gpu_study.sh MPS=1
