config:
  out: studies/paper_cpu
  scenarios:
  - reach
  algos:
  - nge_prune
  seeds:
  - 0
  ablations: []
  ablation_scenarios: null
  evolve: {}
  eval:
    envs: 64
  per_scenario: {}
  device: cpu
  cpus_per_run: 1.0
  runs_per_gpu: 16
  retries: 1
  address: null
  num_cpus: 1
  num_gpus: null
  object_store_mb: 200
  video: false
  fresh_worker: true
runs:
- id: reach-nge_prune-s0
  scenario: reach
  method: nge_prune
  algo: nge_prune
  ablation: null
  seed: 0
  evolve_words:
  - scenario=reach
  - algo=nge_prune
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
