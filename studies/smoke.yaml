# A 2 x 2 x 2 grid in about two minutes on 2 CPU cores (the test's grid): tiny evolutions and
# PPO budgets far too small to mean anything; it checks the machinery, not the science.
out: studies/smoke
scenarios: [reach, 2d]
algos: [random, tame]
seeds: 2
evolve: {generations: 1, population: 2, episodes: 2, classifier.epochs: 1, rollout.steps: 50}
eval: {steps: 4096, envs: 2, steps_per_env: 32}
per_scenario:
  2d: {eval: {tasks: [forward]}}
num_cpus: 2
object_store_mb: 100
cpus_per_run: 1
fresh_worker: false
