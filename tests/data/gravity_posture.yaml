# Test problem with a known optimum: a 2 mm seam welded in 20 s, so the joint torques are pure gravity
# and the arm's best posture follows from a 1-D scan over its reach. Wheels do not count (weight 0);
# the torch must stay vertical (0.05 deg); nothing else binds (tiny workpiece, no keep-out clearance).
name: gravity_posture
mount:
  offset: [0.22, 0.0]
workpiece:
  height: 0.32
  x: [0.995, 1.005]
  y: [-0.005, 0.005]
seam:
  type: line
  start: [1.0, -0.001]
  end: [1.0, 0.001]
torch:
  work_angle_deg: 90
  travel_angle_deg: 0
timing:
  duration: 20.0
  max_acceleration: 0.001
  max_jerk: 0.01
platform:
  motion: stationary
  path: [[0.45, 0.0]]
limits:
  keepout_clearance: 0.0
  min_normal_load: 0.0
solver:
  nodes: 12
  angle_tolerance_deg: 0.05
  weights: {joints: 1.0, wheels: 0.0}
