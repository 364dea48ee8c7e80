# NGE-like and NGE-Pruning at the paper's budgets (SPEC 5: population 24, 60 generations, each
# body's GraphConv policy fine-tuned episodes x rollout.steps env steps a generation, TAME's total)
# on one GPU. Every body's env is padded to the scenario's largest body (nge.fixed_sizes: null = on
# CUDA), so a run compiles one mujoco_warp model. One run at a time whose generation fine-tunes its
# 24 bodies in 12 worker processes (nge.workers, under CUDA MPS: the same run as one process), so a
# generation is 2 rounds of fine-tunings instead of 24 and a run can finish within a device call or
# two (an unfinished NGE run's checkpoint is ~33 MB: one fits the call's pack, 16 would not).
# Nothing of this grid has run yet: one NGE body's generation took 1.7-2.2 s alone on an H100 (reach;
# docs/benchmarks.md "NGE-like on the GPU"); how 12 workers share the GPU is not measured.
#   MPS=1 STATE_IN=.gpustate_nge bash studies/gpu_study.sh studies/gpu_nge.yaml 560
# docs/results.md, "NGE on the GPU, warm, one model shape"; the record of finished cells: studies/record/gpu_nge.
out: studies/gpu_nge
scenarios: [reach, push, 2d, cheetah, 3d]
algos: [nge, nge_prune]
seeds: 3
eval: {envs: 64}
device: cuda
evolve: {nge.workers: 12}
cpus_per_run: 12     # torch threads shared out among the workers: one each
runs_per_gpu: 1
