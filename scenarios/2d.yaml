# 2D locomotion (SPEC sections 2-3). Bodies move in the x-z plane over a 1-D Gaussian-mixture terrain.
name: 2d
kind: locomotion
morphology:
  extent_max: [0.75, 0.0, 0.75]   # per axis; extents are sampled in [-max, max]
  extent_sign: symmetric          # symmetric: U(-max, max) per axis; positive: x = abs(U(-max, max)) (arms)
  radius: [0.04, 0.07]
  limit: [30.0, 70.0]             # symmetric joint range, degrees
  gear: [50, 89]                  # integers: int(U(50, 90)) (SPEC 2)
  root: planar                    # slide x, slide z, hinge y to the world
  hinge_axes: [hinge_y]
  allow_fixed: false
  max_children: 3                 # sampling: 3 trials per node (SPEC 2)
  child_tries: 3
  child_prob: 0.3
  min_nodes: 3
  max_nodes: 10
  min_joints: 3                   # sampling redraws until >= 3 joints; mutation may leave 2
  chain: false
  fixed_attachment: null
  fixed_structure: false
  sample_retries: 200
  hinge_frame: world              # each hinge about its type's world axis (parent_limb: 3d's rule, SPEC 2)
mutation:
  node_prob: 0.35
  geometry_prob: 0.4
  extent_std: 0.125
  radius_std_frac: 0.2            # std = (radius range) / 5
  attachment_std: 0.2
  joint_prob: 0.2
  limit_std: 20.0
  gear_std: 12.0
  axis_change_prob: 0.0
  leaf_remove_prob: 0.08
  grow_prob: 0.1
  grow_max_children: 2            # mutation grows only nodes with fewer children (sampling allows 3)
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
  kind: gauss1d
  count: 8
  mean_range: [-4.0, 4.0]
  std_range: [0.2, 0.8]
  max_height: 0.2
  half_size: [4.0, 0.25]          # points x_i = linspace(-4, 4, 60); columns 0.25 deep in y (SPEC 3)
  resolution: [60, 2]             # 60 points in x; its box columns: half-size 4/60 = 1/15
  form: boxes                     # the release's box columns (SPEC 3); hfield: a height field, not the paper's experiment
fitness:
  lam: 0.25
evaluation:                       # SPEC 6: the tasks PPO evaluates a body on (evaluate/tasks.py's TASKS)
  tasks: [forward, backward, jump]
  goal_tasks: ["goal_x-8", "goal_x-4", "goal_x+4", "goal_x+8"]  # the `goals` group
  human: cheetah                    # Table 1's Human column: a predefined body
