# The paper's study at the paper's budgets (SPEC 5-7): every scenario, every method, 3 seeds, and
# the ablations of TAME on 2d and reach. Meant for a GPU machine or a cluster (address=auto); on a
# 2-core CPU it would take days.
out: studies/paper
scenarios: [cheetah, 2d, 3d, reach, push]
algos: [tame, tamr, random, human]   # add nge, nge_prune once evolve has them
seeds: 3
ablations: [swapped_primitive, same_primitive, no_terrain, no_resets, lambda_1, varea]
ablation_scenarios: [2d, reach]
eval: {envs: 64}         # 512 would count no 1000-step episode at 500k steps (eval.envs refuses it)
device: auto
cpus_per_run: 1
runs_per_gpu: 16     # measured best under CUDA MPS (docs/benchmarks.md); studies/gpu_study.sh MPS=1
