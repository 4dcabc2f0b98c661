# yaml-language-server: $schema=problem.schema.json
# Seed paper, case study 2b: the zig-zag weldment of case 2a with the arm mounted 0.125 m from the
# platform's centre of mass, toward the front wheels.
# Left open by the paper, chosen here [E]: everything as in case2_zigzag_cg, and the platform path is
# moved back by the same 0.125 m, so the arm's base travels the same world path and the arm runs the
# same joint trajectory: the two cases differ only in where the arm sits on the platform, which is
# how we read "shifting the manipulator towards the front wheels".
name: case2_zigzag_offset
description: "Paper case 2b: as case 2a with the arm shifted 0.125 m toward the front wheels"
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
