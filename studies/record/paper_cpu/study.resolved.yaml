config:
  out: studies/paper_cpu
  scenarios:
  - push
  algos:
  - random
  - human
  - tamr
  - tame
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
- id: push-random-s0
  scenario: push
  method: random
  algo: random
  ablation: null
  seed: 0
  evolve_words:
  - scenario=push
  - algo=random
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: push-random-s1
  scenario: push
  method: random
  algo: random
  ablation: null
  seed: 1
  evolve_words:
  - scenario=push
  - algo=random
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: push-random-s2
  scenario: push
  method: random
  algo: random
  ablation: null
  seed: 2
  evolve_words:
  - scenario=push
  - algo=random
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: push-human-s0
  scenario: push
  method: human
  algo: human
  ablation: null
  seed: 0
  evolve_words: null
  body: reacher
  eval:
    envs: 64
- id: push-human-s1
  scenario: push
  method: human
  algo: human
  ablation: null
  seed: 1
  evolve_words: null
  body: reacher
  eval:
    envs: 64
- id: push-human-s2
  scenario: push
  method: human
  algo: human
  ablation: null
  seed: 2
  evolve_words: null
  body: reacher
  eval:
    envs: 64
- id: push-tamr-s0
  scenario: push
  method: tamr
  algo: tamr
  ablation: null
  seed: 0
  evolve_words:
  - scenario=push
  - algo=tamr
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: push-tamr-s1
  scenario: push
  method: tamr
  algo: tamr
  ablation: null
  seed: 1
  evolve_words:
  - scenario=push
  - algo=tamr
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: push-tamr-s2
  scenario: push
  method: tamr
  algo: tamr
  ablation: null
  seed: 2
  evolve_words:
  - scenario=push
  - algo=tamr
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: push-tame-s0
  scenario: push
  method: tame
  algo: tame
  ablation: null
  seed: 0
  evolve_words:
  - scenario=push
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: push-tame-s1
  scenario: push
  method: tame
  algo: tame
  ablation: null
  seed: 1
  evolve_words:
  - scenario=push
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: push-tame-s2
  scenario: push
  method: tame
  algo: tame
  ablation: null
  seed: 2
  evolve_words:
  - scenario=push
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
