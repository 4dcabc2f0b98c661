# yaml-language-server: $schema=problem.schema.json
# Seed paper, case study 1a: butt weld of two 8 mm mild-steel plates, 440 mm long, in 72 s, with the
# platform standing still (the seam lies within the arm's reach).
# Left open by the paper, chosen here [E]: the plates lie on a low fixture with their top at 0.32 m
# (the SCORBOT on a 0.25 m deck cannot reach down to a 0.9 m table); the seam runs across the front
# of the platform, 0.36 m ahead of the arm's base axis; the arm sits at the default 0.125 m forward
# offset; the torch is perpendicular to the plates (butt joint: 90 deg work angle, no travel angle,
# which a 5-axis arm can hold everywhere on the seam).
name: case1_straight_440
description: "Paper case 1a: 440 mm straight seam, 72 s, platform stationary"
mount:
  offset: [0.125, 0.0]
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.40, 0.58]
  y: [-0.25, 0.25]
seam:
  type: line
  start: [0.485, -0.22]
  end: [0.485, 0.22]
torch:
  work_angle_deg: 90
  travel_angle_deg: 0
timing:
  duration: 72.0          # s, from the paper (6.1 mm/s)
  max_acceleration: 0.02  # m/s^2 along the seam [E]
  max_jerk: 0.2           # m/s^3 [E]
platform:
  motion: stationary
  path: [[0.0, 0.0]]
  yaw_deg: 0
baseline:
  knots: 25
