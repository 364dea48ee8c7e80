config:
  out: /work/main/studies/paper_cpu
  scenarios:
  - 2d
  algos:
  - tame
  seeds:
  - 2
  ablations: []
  ablation_scenarios: null
  evolve: {}
  eval:
    envs: 64
  per_scenario: {}
  device: cpu
  cpus_per_run: 1.0
  runs_per_gpu: 4
  retries: 1
  address: null
  num_cpus: 1
  num_gpus: null
  object_store_mb: null
  video: false
  fresh_worker: true
runs:
- id: 2d-tame-s2
  scenario: 2d
  method: tame
  algo: tame
  ablation: null
  seed: 2
  evolve_words:
  - scenario=2d
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
