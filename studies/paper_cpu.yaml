# The 2d and reach cells of the paper's Table 1 at the paper's budgets (studies/paper.yaml's grid:
# 60 generations, population 24 x 32 episodes, the paper's PPO steps per task), on a 2-core CPU,
# two runs at a time, grown a little every session while no GPU is lent (docs/results.md). The
# finished cells are kept in studies/record/paper_cpu (python -m tame_warp.shipping record ...),
# and a new machine continues with `python -m tame_warp.shipping restore studies/record/paper_cpu
# studies/paper_cpu.yaml` before the study command.
out: studies/paper_cpu
scenarios: [reach, 2d]
algos: [tame, tamr, random, human]
seeds: 3
eval: {envs: 64}
device: cpu
cpus_per_run: 1      # two runs at a time on the 2 cores (threads=1 each: docs/runs.md)
