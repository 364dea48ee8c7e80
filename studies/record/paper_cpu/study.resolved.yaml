config:
  out: /work/main/studies/paper_cpu
  scenarios:
  - 2d
  algos:
  - random
  - human
  seeds:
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
  runs_per_gpu: 4
  retries: 1
  address: null
  num_cpus: 1
  num_gpus: null
  object_store_mb: null
  video: false
  fresh_worker: true
runs:
- id: 2d-random-s1
  scenario: 2d
  method: random
  algo: random
  ablation: null
  seed: 1
  evolve_words:
  - scenario=2d
  - algo=random
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-random-s2
  scenario: 2d
  method: random
  algo: random
  ablation: null
  seed: 2
  evolve_words:
  - scenario=2d
  - algo=random
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-human-s1
  scenario: 2d
  method: human
  algo: human
  ablation: null
  seed: 1
  evolve_words: null
  body: cheetah
  eval:
    envs: 64
- id: 2d-human-s2
  scenario: 2d
  method: human
  algo: human
  ablation: null
  seed: 2
  evolve_words: null
  body: cheetah
  eval:
    envs: 64
