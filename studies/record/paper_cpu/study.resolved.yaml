config:
  out: studies/paper_cpu
  scenarios:
  - reach
  - 2d
  algos:
  - tamr
  seeds:
  - 0
  - 1
  - 2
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
  object_store_mb: null
  video: false
  fresh_worker: true
runs:
- id: reach-tamr-s0
  scenario: reach
  method: tamr
  algo: tamr
  ablation: null
  seed: 0
  evolve_words:
  - scenario=reach
  - algo=tamr
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: reach-tamr-s1
  scenario: reach
  method: tamr
  algo: tamr
  ablation: null
  seed: 1
  evolve_words:
  - scenario=reach
  - algo=tamr
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: reach-tamr-s2
  scenario: reach
  method: tamr
  algo: tamr
  ablation: null
  seed: 2
  evolve_words:
  - scenario=reach
  - algo=tamr
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tamr-s0
  scenario: 2d
  method: tamr
  algo: tamr
  ablation: null
  seed: 0
  evolve_words:
  - scenario=2d
  - algo=tamr
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tamr-s1
  scenario: 2d
  method: tamr
  algo: tamr
  ablation: null
  seed: 1
  evolve_words:
  - scenario=2d
  - algo=tamr
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tamr-s2
  scenario: 2d
  method: tamr
  algo: tamr
  ablation: null
  seed: 2
  evolve_words:
  - scenario=2d
  - algo=tamr
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
