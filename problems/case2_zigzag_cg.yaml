# yaml-language-server: $schema=problem.schema.json
# Seed paper, case study 2a: zig-zag weldment A-B-C-D-E (4 legs, 600 mm torch path) in 50 s while the
# platform follows a 200 mm straight ("dotted") path; the arm is mounted at the platform's centre of mass.
# Left open by the paper, chosen here [E]: four equal 150 mm legs alternating 80 mm in depth and
# 126.9 mm sideways; the plates' top at 0.32 m; the platform drives sideways 200 mm (yaw 0); torch
# perpendicular to the plate. With the arm at the centre it must reach over 0.30 m of its own deck,
# so the plate edge sits 25 mm in front of the platform (keep-out clearance 20 mm here).
name: case2_zigzag_cg
description: "Paper case 2a: 600 mm zig-zag A-B-C-D-E, 50 s, platform 200 mm, arm at the centre of mass"
mount:
  offset: [0.0, 0.0]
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
  path: [[0.0, -0.1], [0.0, 0.1]]
  yaw_deg: 0
  max_acceleration: 0.02   # m/s^2 [E]
  max_jerk: 0.2            # m/s^3 [E]
limits:
  keepout_clearance: 0.02
baseline:
  knots: 41
