# yaml-language-server: $schema=problem.schema.json
# Co-design on the seed paper's case study 2: the zig-zag weldment of case2_zigzag_offset, with the arm's
# mount offset left free on the deck (the model's mount bounds) for the optimizer to choose. The
# baseline (the paper's method) keeps the 0.125 m offset and its platform path; the optimizer chooses
# the platform motion, the arm motion and where the arm is bolted, all at once.
name: case2_zigzag_free_mount
description: "Case 2 co-design: zig-zag weld with the mount offset free on the deck"
mount:
  offset: [0.125, 0.0]   # the baseline's; the optimizer's start
  free: true
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.325, 0.50]
  y: [-0.30, 0.30]
seam:
  type: polyline
  points:                  # A, B, C, D, E
    - [0.34, -0.253772]
    - [0.42, -0.126886]
    - [0.34, 0.0]
    - [0.42, 0.126886]
    - [0.34, 0.253772]
torch:
  work_angle_deg: 90
  travel_angle_deg: 0
timing:
  duration: 50.0           # s, from the paper (12 mm/s average)
  max_acceleration: 0.02   # m/s^2 [E]
  max_jerk: 0.2            # m/s^3 [E]
platform:
  motion: line
  path: [[-0.125, -0.1], [-0.125, 0.1]]
  yaw_deg: 0
  max_acceleration: 0.02   # m/s^2 [E]
  max_jerk: 0.2            # m/s^3 [E]
limits:
  keepout_clearance: 0.02
baseline:
  knots: 41
