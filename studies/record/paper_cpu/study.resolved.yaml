config:
  out: studies/paper_cpu
  scenarios:
  - reach
  algos:
  - human
  - random
  - tame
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
  runs_per_gpu: 4
  retries: 1
  address: null
  num_cpus: 1
  num_gpus: null
  object_store_mb: null
  video: false
  fresh_worker: true
runs:
- id: reach-human-s0
  scenario: reach
  method: human
  algo: human
  ablation: null
  seed: 0
  evolve_words: null
  body: reacher
  eval:
    envs: 64
- id: reach-human-s1
  scenario: reach
  method: human
  algo: human
  ablation: null
  seed: 1
  evolve_words: null
  body: reacher
  eval:
    envs: 64
- id: reach-human-s2
  scenario: reach
  method: human
  algo: human
  ablation: null
  seed: 2
  evolve_words: null
  body: reacher
  eval:
    envs: 64
- id: reach-random-s0
  scenario: reach
  method: random
  algo: random
  ablation: null
  seed: 0
  evolve_words:
  - scenario=reach
  - algo=random
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: reach-random-s1
  scenario: reach
  method: random
  algo: random
  ablation: null
  seed: 1
  evolve_words:
  - scenario=reach
  - algo=random
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: reach-random-s2
  scenario: reach
  method: random
  algo: random
  ablation: null
  seed: 2
  evolve_words:
  - scenario=reach
  - algo=random
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: reach-tame-s0
  scenario: reach
  method: tame
  algo: tame
  ablation: null
  seed: 0
  evolve_words:
  - scenario=reach
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: reach-tame-s1
  scenario: reach
  method: tame
  algo: tame
  ablation: null
  seed: 1
  evolve_words:
  - scenario=reach
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: reach-tame-s2
  scenario: reach
  method: tame
  algo: tame
  ablation: null
  seed: 2
  evolve_words:
  - scenario=reach
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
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
