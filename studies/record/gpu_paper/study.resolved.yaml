config:
  out: /tmp/gpu_study/gpu_paper
  scenarios:
  - cheetah
  - 2d
  - reach
  - push
  - 3d
  algos:
  - human
  - tame
  - random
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
- id: cheetah-human-s0
  scenario: cheetah
  method: human
  algo: human
  ablation: null
  seed: 0
  evolve_words: null
  body: cheetah
  eval:
    envs: 64
- id: cheetah-human-s1
  scenario: cheetah
  method: human
  algo: human
  ablation: null
  seed: 1
  evolve_words: null
  body: cheetah
  eval:
    envs: 64
- id: cheetah-human-s2
  scenario: cheetah
  method: human
  algo: human
  ablation: null
  seed: 2
  evolve_words: null
  body: cheetah
  eval:
    envs: 64
- id: cheetah-tame-s0
  scenario: cheetah
  method: tame
  algo: tame
  ablation: null
  seed: 0
  evolve_words:
  - scenario=cheetah
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: cheetah-tame-s1
  scenario: cheetah
  method: tame
  algo: tame
  ablation: null
  seed: 1
  evolve_words:
  - scenario=cheetah
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: cheetah-tame-s2
  scenario: cheetah
  method: tame
  algo: tame
  ablation: null
  seed: 2
  evolve_words:
  - scenario=cheetah
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: cheetah-random-s0
  scenario: cheetah
  method: random
  algo: random
  ablation: null
  seed: 0
  evolve_words:
  - scenario=cheetah
  - algo=random
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: cheetah-random-s1
  scenario: cheetah
  method: random
  algo: random
  ablation: null
  seed: 1
  evolve_words:
  - scenario=cheetah
  - algo=random
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: cheetah-random-s2
  scenario: cheetah
  method: random
  algo: random
  ablation: null
  seed: 2
  evolve_words:
  - scenario=cheetah
  - algo=random
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: cheetah-tamr-s0
  scenario: cheetah
  method: tamr
  algo: tamr
  ablation: null
  seed: 0
  evolve_words:
  - scenario=cheetah
  - algo=tamr
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: cheetah-tamr-s1
  scenario: cheetah
  method: tamr
  algo: tamr
  ablation: null
  seed: 1
  evolve_words:
  - scenario=cheetah
  - algo=tamr
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: cheetah-tamr-s2
  scenario: cheetah
  method: tamr
  algo: tamr
  ablation: null
  seed: 2
  evolve_words:
  - scenario=cheetah
  - algo=tamr
  - seed=2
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
- id: 3d-tame-s0
  scenario: 3d
  method: tame
  algo: tame
  ablation: null
  seed: 0
  evolve_words:
  - scenario=3d
  - algo=tame
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 3d-tame-s1
  scenario: 3d
  method: tame
  algo: tame
  ablation: null
  seed: 1
  evolve_words:
  - scenario=3d
  - algo=tame
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 3d-tame-s2
  scenario: 3d
  method: tame
  algo: tame
  ablation: null
  seed: 2
  evolve_words:
  - scenario=3d
  - algo=tame
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 3d-random-s0
  scenario: 3d
  method: random
  algo: random
  ablation: null
  seed: 0
  evolve_words:
  - scenario=3d
  - algo=random
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 3d-random-s1
  scenario: 3d
  method: random
  algo: random
  ablation: null
  seed: 1
  evolve_words:
  - scenario=3d
  - algo=random
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 3d-random-s2
  scenario: 3d
  method: random
  algo: random
  ablation: null
  seed: 2
  evolve_words:
  - scenario=3d
  - algo=random
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
- id: 3d-tamr-s0
  scenario: 3d
  method: tamr
  algo: tamr
  ablation: null
  seed: 0
  evolve_words:
  - scenario=3d
  - algo=tamr
  - seed=0
  - progress=false
  body: null
  eval:
    envs: 64
- id: 3d-tamr-s1
  scenario: 3d
  method: tamr
  algo: tamr
  ablation: null
  seed: 1
  evolve_words:
  - scenario=3d
  - algo=tamr
  - seed=1
  - progress=false
  body: null
  eval:
    envs: 64
- id: 3d-tamr-s2
  scenario: 3d
  method: tamr
  algo: tamr
  ablation: null
  seed: 2
  evolve_words:
  - scenario=3d
  - algo=tamr
  - seed=2
  - progress=false
  body: null
  eval:
    envs: 64
