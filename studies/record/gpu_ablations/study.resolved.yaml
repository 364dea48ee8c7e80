config:
  out: /tmp/gpu_study/gpu_ablations
  scenarios:
  - 2d
  algos:
  - tame
  seeds:
  - 0
  - 1
  - 2
  ablations:
  - swapped_primitive
  - same_primitive
  - no_terrain
  - no_resets
  - lambda_1
  - varea
  ablation_scenarios: null
  evolve: {}
  eval:
    envs: 64
  per_scenario: {}
  device: cuda
  cpus_per_run: 1.0
  runs_per_gpu: 16
  retries: 1
  address: null
  num_cpus: null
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
- id: 2d-tame-s1
  scenario: 2d
  method: tame
  algo: tame
  ablation: null
  seed: 1
  evolve_words:
  - scenario=2d
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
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
- id: 2d-tame-swapped_primitive-s0
  scenario: 2d
  method: tame+swapped_primitive
  algo: tame
  ablation: swapped_primitive
  seed: 0
  evolve_words:
  - primitive=constant
  - scenario=2d
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-swapped_primitive-s1
  scenario: 2d
  method: tame+swapped_primitive
  algo: tame
  ablation: swapped_primitive
  seed: 1
  evolve_words:
  - primitive=constant
  - scenario=2d
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-swapped_primitive-s2
  scenario: 2d
  method: tame+swapped_primitive
  algo: tame
  ablation: swapped_primitive
  seed: 2
  evolve_words:
  - primitive=constant
  - scenario=2d
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-same_primitive-s0
  scenario: 2d
  method: tame+same_primitive
  algo: tame
  ablation: same_primitive
  seed: 0
  evolve_words:
  - same_primitive=true
  - scenario=2d
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-same_primitive-s1
  scenario: 2d
  method: tame+same_primitive
  algo: tame
  ablation: same_primitive
  seed: 1
  evolve_words:
  - same_primitive=true
  - scenario=2d
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-same_primitive-s2
  scenario: 2d
  method: tame+same_primitive
  algo: tame
  ablation: same_primitive
  seed: 2
  evolve_words:
  - same_primitive=true
  - scenario=2d
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-no_terrain-s0
  scenario: 2d
  method: tame+no_terrain
  algo: tame
  ablation: no_terrain
  seed: 0
  evolve_words:
  - terrain=false
  - scenario=2d
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-no_terrain-s1
  scenario: 2d
  method: tame+no_terrain
  algo: tame
  ablation: no_terrain
  seed: 1
  evolve_words:
  - terrain=false
  - scenario=2d
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-no_terrain-s2
  scenario: 2d
  method: tame+no_terrain
  algo: tame
  ablation: no_terrain
  seed: 2
  evolve_words:
  - terrain=false
  - scenario=2d
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-no_resets-s0
  scenario: 2d
  method: tame+no_resets
  algo: tame
  ablation: no_resets
  seed: 0
  evolve_words:
  - classifier.reset_every=0
  - scenario=2d
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-no_resets-s1
  scenario: 2d
  method: tame+no_resets
  algo: tame
  ablation: no_resets
  seed: 1
  evolve_words:
  - classifier.reset_every=0
  - scenario=2d
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-no_resets-s2
  scenario: 2d
  method: tame+no_resets
  algo: tame
  ablation: no_resets
  seed: 2
  evolve_words:
  - classifier.reset_every=0
  - scenario=2d
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-lambda_1-s0
  scenario: 2d
  method: tame+lambda_1
  algo: tame
  ablation: lambda_1
  seed: 0
  evolve_words:
  - lam=1.0
  - scenario=2d
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-lambda_1-s1
  scenario: 2d
  method: tame+lambda_1
  algo: tame
  ablation: lambda_1
  seed: 1
  evolve_words:
  - lam=1.0
  - scenario=2d
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-tame-lambda_1-s2
  scenario: 2d
  method: tame+lambda_1
  algo: tame
  ablation: lambda_1
  seed: 2
  evolve_words:
  - lam=1.0
  - scenario=2d
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-varea-s0
  scenario: 2d
  method: varea
  algo: varea
  ablation: null
  seed: 0
  evolve_words:
  - scenario=2d
  - algo=varea
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-varea-s1
  scenario: 2d
  method: varea
  algo: varea
  ablation: null
  seed: 1
  evolve_words:
  - scenario=2d
  - algo=varea
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 2d-varea-s2
  scenario: 2d
  method: varea
  algo: varea
  ablation: null
  seed: 2
  evolve_words:
  - scenario=2d
  - algo=varea
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
