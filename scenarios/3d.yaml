# 3D locomotion: free-floating root over a 2-D Gaussian-mixture terrain.
name: 3d
kind: locomotion
morphology:
  extent_max: [0.75, 0.75, 0.75]
  extent_sign: symmetric          # symmetric: U(-max, max) per axis; positive: x = abs(U(-max, max)) (arms)
  radius: [0.035, 0.07]
  limit: [30.0, 70.0]
  gear: [50, 99]                  # integers: int(U(50, 100)) (SPEC 2)
  root: free
  hinge_axes: [hinge_y, hinge_z]
  allow_fixed: false
  max_children: 3                 # sampling: 3 trials per node (SPEC 2)
  child_tries: 3
  child_prob: 0.32
  min_nodes: 3
  max_nodes: 10
  min_joints: 3                   # sampling redraws until >= 3 joints; mutation may leave 2
  chain: false
  fixed_attachment: null
  fixed_structure: false
  sample_retries: 200
  hinge_frame: parent_limb        # about the parent limb's frame, the root's children the world's (SPEC 2)
mutation:
  node_prob: 0.35
  geometry_prob: 0.4
  extent_std: 0.125
  radius_std_frac: 0.2
  attachment_std: 0.2
  joint_prob: 0.24
  limit_std: 20.0
  gear_std: 12.0
  axis_change_prob: 0.33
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
  start_clearance: 0.18
  total_mass: null
rollout:
  steps: 350
  primitive: cosine
  reset_noise: 0.001
  state: bodies
  state_noise: 0.05
  state_noise_mode: per_value
terrain:
  kind: gauss2d
  count: 10
  mean_range: [-4.0, 4.0]
  std_range: [0.3, 1.2]           # variances of the 2-D Gaussians
  max_height: 0.25
  half_size: [4.0, 4.0]           # the release's 30 x 30 points over [-4, 4]^2 (SPEC 3 Terrain)
  resolution: [30, 30]            # points in x, y; its box columns: half-size 4/30 = 2/15
  form: boxes                     # the release's box columns (SPEC 3); hfield: a height field, not the paper's experiment
fitness:
  lam: 0.2
evaluation:                       # SPEC 6: the tasks PPO evaluates a body on (evaluate/tasks.py's TASKS)
  tasks: ["+x", "-x", "+y", "-y"]
  goal_tasks: ["goal_+4_+0", "goal_-4_+0", "goal_+0_+4", "goal_+0_-4"]  # the `goals` group
  human: null                      # no Human body (the paper's -)
