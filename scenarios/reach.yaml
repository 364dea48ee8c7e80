# Planar arm with a fixed base at (0, 0, 0.1); constant-torque primitives; final state = body positions.
name: reach
kind: arm
unchanged_since: "2026-12-15"    # SPEC 9 (2026-12-18) left reach's bodies, scene and episodes alone: its runs stay current (experiment.py)
morphology:
  extent_max: [0.75, 0.0, 0.0]
  extent_sign: positive          # positive: x = abs(U(-max, max)), so arms start straight (SPEC 2)
  radius: [0.04, 0.07]
  limit: [90.0, 175.0]
  gear: [70, 79]                  # integers: int(U(70, 80)) (SPEC 2)
  root: fixed_base
  hinge_axes: [hinge_z]
  allow_fixed: false
  max_children: 1
  child_tries: 1
  child_prob: 1.0
  min_nodes: 3                    # nodes counting the base (SPEC 2 "Arm base")
  max_nodes: 6
  min_joints: 2                   # the base has no joint: 3-6 nodes = 2-5 links
  chain: true
  fixed_attachment: 1.0
  fixed_structure: false
  sample_retries: 200
  hinge_frame: world              # each hinge about its type's world axis (parent_limb: 3d's rule, SPEC 2)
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
  grow_prob: 0.2                  # unused by chains: the tip grows with 1 - 0.8^n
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
  mean_range: [0.0, 0.0]
  std_range: [0.0, 0.0]
  max_height: 0.0
  half_size: [3.0, 3.0]
  resolution: [2, 2]
  form: boxes                     # the release's box columns (SPEC 3); hfield: a height field, not the paper's experiment
fitness:
  lam: 0.4
evaluation:                       # SPEC 6: the tasks PPO evaluates a body on (evaluate/tasks.py's TASKS)
  tasks: [reach]
  goal_tasks: []
  human: reacher                    # Table 1's Human column: a predefined body
