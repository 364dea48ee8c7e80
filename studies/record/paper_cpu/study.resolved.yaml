config:
  out: /work/main/studies/paper_cpu
  scenarios:
  - 2d
  algos:
  - tame
  - human
  - random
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
  runs_per_gpu: 4
  retries: 1
  address: null
  num_cpus: 2
  num_gpus: null
  object_store_mb: null
  video: false
  fresh_worker: true
runs:
- id: 2d-tame-s0
  scenario: 2d
  method: tame
  algo: tame
  ablation: null
  seed: 0
  evolve_words:
  - scenario=2d
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-human-s0
  scenario: 2d
  method: human
  algo: human
  ablation: null
  seed: 0
  evolve_words: null
  body: cheetah
  eval:
    envs: 64
- id: 2d-random-s0
  scenario: 2d
  method: random
  algo: random
  ablation: null
  seed: 0
  evolve_words:
  - scenario=2d
  - algo=random
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
