# NGE-like and NGE-Pruning at the paper's budgets (SPEC 5: population 24, 60 generations, each
# body's GraphConv policy fine-tuned 11,200 env steps a generation, as many env steps as TAME's run)
# on one GPU, 16 runs under CUDA MPS as studies/gpu_paper.yaml. Every body's env is padded to the
# scenario's largest body (nge.fixed_sizes: null = on CUDA), so a run compiles one mujoco_warp model.
# 3d is left out: its per-body model upload on the columns (~25 s, docs/benchmarks.md) would cost
# ~10 minutes a generation until the upload is linear in what can collide.
#   MPS=1 STATE_IN=.gpustate_nge bash studies/gpu_study.sh studies/gpu_nge.yaml 560
# docs/results.md, "NGE on the GPU"; the record of finished cells: studies/record/gpu_nge.
out: studies/gpu_nge
scenarios: [reach, push, 2d, cheetah]
algos: [nge, nge_prune]
seeds: 3
eval: {envs: 64}
device: cuda
cpus_per_run: 1
runs_per_gpu: 16
