# NGE-like and NGE-Pruning at the paper's budgets (SPEC 5: population 24, 60 generations, each
# body's GraphConv policy fine-tuned episodes x rollout.steps env steps a generation, TAME's total)
# on one GPU, 16 runs under CUDA MPS as studies/gpu_paper.yaml. Every body's env is padded to the
# scenario's largest body (nge.fixed_sizes: null = on CUDA), so a run compiles one mujoco_warp model.
# Nothing of this grid has run yet: one NGE body's generation took 1.7-2.2 s alone on an H100 (reach;
# docs/benchmarks.md "NGE-like on the GPU"), how well 16 runs share the GPU is not measured.
#   MPS=1 STATE_IN=.gpustate_nge bash studies/gpu_study.sh studies/gpu_nge.yaml 560
# docs/results.md, "NGE on the GPU, warm, one model shape"; the record of finished cells: studies/record/gpu_nge.
out: studies/gpu_nge
scenarios: [reach, push, 2d, cheetah, 3d]
algos: [nge, nge_prune]
seeds: 3
eval: {envs: 64}
device: cuda
cpus_per_run: 1
runs_per_gpu: 16
