run:
  scenario: reach
  algo: nge_prune
  generations: 60
  population: 24
  episodes: 32
  seed: 0
  backend: native
  device: cpu
  out: studies/paper_cpu/runs/reach-nge_prune-s0
  resume: false
  preset: none
  precision: auto
  threads: 1
  top_fraction: 0.06
  elite: 3
  lam: null
  same_primitive: false
  terrain: true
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
  name: reach
  kind: arm
  morphology:
    extent_max:
    - 0.75
    - 0.0
    - 0.0
    extent_sign: positive
    radius:
    - 0.04
    - 0.07
    limit:
    - 90.0
    - 175.0
    gear:
    - 70.0
    - 79.0
    root: fixed_base
    hinge_axes:
    - hinge_z
    allow_fixed: false
    max_children: 1
    child_tries: 1
    child_prob: 1.0
    min_nodes: 3
    max_nodes: 6
    min_joints: 2
    chain: true
    fixed_attachment: 1.0
    fixed_structure: false
    sample_retries: 200
    hinge_frame: world
  mutation:
    node_prob: 0.35
    geometry_prob: 0.4
    extent_std: 0.125
    radius_std_frac: 0.2
    attachment_std: 0.0
    joint_prob: 0.2
    limit_std: 30.0
    gear_std: 10.0
    axis_change_prob: 0.0
    leaf_remove_prob: 0.2
    grow_prob: 0.2
    grow_max_children: 1
    node_retries: 100
    grow_retries: 250
  physics:
    timestep: 0.01
    integrator: rk4
    condim: 3
    friction: 0.7
    damping: 1.0
    armature: 1.0
    stiffness: 0.0
    start_clearance: 0.0
    total_mass: null
  rollout:
    steps: 100
    primitive: constant
    reset_noise: 0.001
    state: bodies
    state_noise: 0.2
    state_noise_mode: shared_offset
  terrain:
    kind: none
    count: 0
    mean_range:
    - 0.0
    - 0.0
    std_range:
    - 0.0
    - 0.0
    max_height: 0.0
    half_size:
    - 3.0
    - 3.0
    resolution:
    - 2
    - 2
    form: boxes
  fitness:
    lam: 0.4
  evaluation:
    tasks:
    - reach
    goal_tasks: []
    human: reacher
scenario_overrides: []
experiment:
  version: '2026-12-15'
  python: 3.11.7
  packages:
    mujoco: 4.0.1
    mujoco-warp: 4.0.0
    warp-lang: 1.19.0
    torch: 2.13.0+cpu
    torch-geometric: 2.8.1
    numpy: 2.4.6
    rsl-rl-lib: 5.5.1
  machine: AMD EPYC, 2 cores, AVX2
