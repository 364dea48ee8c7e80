# The reduced study of studies/reduced.yaml again, on the corrected experiment (SPEC section 8, 2026-12-15).
# The reduced study of docs/results.md: reach and 2d, TAME vs TAMR vs Random vs the human design,
# 3 seeds, on a 2-core CPU in about an hour. Reduced from the paper (stated in docs/results.md):
#  - 16 generations instead of 60 (population 24 and 32 episodes per body as in the paper), so a
#    TAME run makes 48 + 15 x 24 = 408 bodies; TAMR ranks the same number of random bodies (408,
#    not 1440), so both see the same number of bodies;
#  - PPO budgets at 0.2 x the paper's: 100k steps per 2d task (3 tasks), 200k for reach.
out: studies/reduced_v2
scenarios: [reach, 2d]
algos: [tame, tamr, random, human]
seeds: 3
evolve: {generations: 16, tamr_bodies: 408}
eval: {scale: 0.2, envs: 64}
device: cpu
cpus_per_run: 1      # two runs at a time on the 2 cores
