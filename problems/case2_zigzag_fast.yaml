# yaml-language-server: $schema=problem.schema.json
# Case 2b of the seed paper welded 5x faster [E]: the same zig-zag, mount and platform path as
# case2_zigzag_offset, in 10 s instead of 50 s (60 mm/s average), with the seam's and the platform's
# acceleration and jerk limits raised so that the time laws can keep up. A check that the optimizer's
# regularizer keeps its share of the objective on a faster seam than the one its weight was chosen on.
name: case2_zigzag_fast
description: "Paper case 2b welded 5x faster: 10 s, 60 mm/s average"
mount:
  offset: [0.125, 0.0]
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
  duration: 10.0           # s: 5x faster than the paper's 50 s [E]
  max_acceleration: 0.5    # m/s^2 [E]
  max_jerk: 5.0            # m/s^3 [E]
platform:
  motion: line
  path: [[-0.125, -0.1], [-0.125, 0.1]]
  yaw_deg: 0
  max_acceleration: 0.5    # m/s^2 [E]
  max_jerk: 5.0            # m/s^3 [E]
limits:
  keepout_clearance: 0.02
baseline:
  knots: 41
