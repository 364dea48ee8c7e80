run:
  scenario: 2d
  algo: tame
  generations: 60
  population: 24
  episodes: 32
  seed: 1
  backend: mjwarp
  device: cuda:0
  out: /tmp/gpu_study/gpu_ablations/runs/2d-tame-no_terrain-s1
  resume: false
  preset: none
  precision: auto
  threads: 1
  top_fraction: 0.06
  elite: 3
  lam: null
  same_primitive: false
  terrain: false
  primitive: null
  progress: false
  classifier:
    epochs: null
    batch_size: 128
    lr: 0.001
    hidden: 192
    aggr: add
    reset_every: 12
    layout: auto
  nge:
    steps: null
    envs: 8
    steps_per_env: null
    hidden: 192
    candidates: 4
    prune_from: 2
  tamr:
    bodies: 1440
    epochs: 30
scenario:
  name: 2d
  kind: locomotion
  morphology:
    extent_max:
    - 0.75
    - 0.0
    - 0.75
    extent_sign: symmetric
    radius:
    - 0.04
    - 0.07
    limit:
    - 30.0
    - 70.0
    gear:
    - 50.0
    - 89.0
    root: planar
    hinge_axes:
    - hinge_y
    allow_fixed: false
    max_children: 3
    child_tries: 3
    child_prob: 0.3
    min_nodes: 3
    max_nodes: 10
    min_joints: 3
    chain: false
    fixed_attachment: null
    fixed_structure: false
    sample_retries: 200
    hinge_frame: world
  mutation:
    node_prob: 0.35
    geometry_prob: 0.4
    extent_std: 0.125
    radius_std_frac: 0.2
    attachment_std: 0.2
    joint_prob: 0.2
    limit_std: 20.0
    gear_std: 12.0
    axis_change_prob: 0.0
    leaf_remove_prob: 0.08
    grow_prob: 0.1
    grow_max_children: 2
    node_retries: 100
    grow_retries: 250
  physics:
    timestep: 0.01
    integrator: euler
    condim: 3
    friction: 0.6
    damping: 3.5
    armature: 0.2
    stiffness: 100.0
    start_clearance: 0.16
    total_mass: null
  rollout:
    steps: 350
    primitive: cosine
    reset_noise: 0.001
    state: bodies
    state_noise: 0.05
    state_noise_mode: per_value
  terrain:
    kind: none
    count: 8
    mean_range:
    - -4.0
    - 4.0
    std_range:
    - 0.2
    - 0.8
    max_height: 0.2
    half_size:
    - 4.0
    - 0.25
    resolution:
    - 60
    - 2
    form: boxes
  fitness:
    lam: 0.25
  evaluation:
    tasks:
    - forward
    - backward
    - jump
    goal_tasks:
    - goal_x-8
    - goal_x-4
    - goal_x+4
    - goal_x+8
    human: cheetah
scenario_overrides:
- terrain.kind=none
experiment:
  version: '2026-12-18'
  python: 3.12.3
  packages:
    mujoco: 4.0.1
    mujoco-warp: 4.0.0
    warp-lang: 1.19.0
    torch: 2.11.0
    torch-geometric: 2.8.0.post1
    numpy: 2.5.2
    rsl-rl-lib: 5.5.1
  machine: Intel(R) Xeon(R) Processor, 16 cores, AVX-512, NVIDIA H100 80GB HBM3
