# The corrected experiment's reduced evolutions (studies/reduced_v2.yaml: 16 generations, TAMR on 408
# bodies) evaluated at the paper's PPO budgets (500k steps per 2d task, 1M for reach). Its run folders
# start as copies of studies/reduced_v2/runs/* without eval/ (docs/results.md gives the command), so
# only the evaluations run.
out: studies/reduced_ppo1_v2
scenarios: [reach, 2d]
algos: [tame, tamr, random, human]
seeds: 3
evolve: {generations: 16, tamr_bodies: 408}
eval: {scale: 1.0, envs: 64}
device: cpu
cpus_per_run: 1      # two runs at a time on the 2 cores
