# Table 1 at the paper's budgets on one GPU (docs/results.md, "Table 1 on the GPU"): every
# scenario x TAME, TAMR, Random, Human x seeds 0-2, 16 runs sharing the GPU under CUDA MPS (the
# measured best: docs/benchmarks.md, "Packing study runs on one GPU"), one CPU each on the
# device's 16 cores. One device call at a time with studies/gpu_study.sh (MPS=1); the record of
# finished cells is kept in studies/record/gpu_paper.
out: studies/gpu_paper
scenarios: [cheetah, 2d, reach, push, 3d]
algos: [human, tame, random, tamr]
seeds: 3
eval: {envs: 64}
device: cuda
cpus_per_run: 1
runs_per_gpu: 16
