# yaml-language-server: $schema=problem.schema.json
# Seed paper, platform-only comparison ("forward vs diagonal motion"): the platform carries the arm
# along a 420 mm straight line in 72 s while the arm holds its pose; the torch welds a seam parallel
# to the path (same length and time law), so only the platform's motion differs between the two files.
# This file: diagonal motion: heading -45 deg, so the platform moves along its own (1, 1) direction; two wheels stand still.
# Left open by the paper, chosen here [E]: arm at the platform centre reaching 0.43 m to the left of
# the path; plates' top at 0.32 m; keep-out clearance 30 mm (the diagonal heading widens the
# footprint's reach toward the plate).
name: platform_diagonal
description: "Paper platform comparison: diagonal motion, arm holding its pose"
mount:
  offset: [0.0, 0.0]
workpiece:
  height: 0.32
  thickness: 0.008
  x: [-0.10, 0.55]
  y: [0.41, 0.60]
seam:
  type: line
  start: [0.0, 0.43]
  end: [0.42, 0.43]
torch:
  work_angle_deg: 90
  travel_angle_deg: 0
timing:
  duration: 72.0
  max_acceleration: 0.02   # m/s^2 [E]; equal to the platform's, so the arm holds still
  max_jerk: 0.2            # m/s^3 [E]
platform:
  motion: line
  path: [[0.0, 0.0], [0.42, 0.0]]
  yaw_deg: -45
  max_acceleration: 0.02
  max_jerk: 0.2
limits:
  keepout_clearance: 0.03
