# The paper's ablations of TAME on 2d (SPEC 7's study: studies/paper.yaml's `ablations`) at the
# paper's budgets on one GPU, 16 runs under CUDA MPS as studies/gpu_paper.yaml. The plain TAME
# cells are gpu_paper's: run with RECORD=studies/record/gpu_paper so they are restored, not rerun:
#   MPS=1 RECORD=studies/record/gpu_paper STATE_IN=.gpustate_abl bash studies/gpu_study.sh studies/gpu_ablations.yaml 560
# (docs/results.md, "The ablations on the GPU"); the record of finished cells is kept in
# studies/record/gpu_ablations.
out: studies/gpu_ablations
scenarios: [2d]
algos: [tame]
seeds: 3
ablations: [swapped_primitive, same_primitive, no_terrain, no_resets, lambda_1, varea]
eval: {envs: 64}
device: cuda
cpus_per_run: 1
runs_per_gpu: 16
