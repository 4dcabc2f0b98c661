# yaml-language-server: $schema=problem.schema.json
# Seed paper, case study 1b: the same butt weld but 860 mm long, still in 72 s. 860 mm is beyond the
# arm's reach, so the platform moves too.
# Left open by the paper, chosen here [E]: plates, height, torch and mount as in case1_straight_440;
# the platform drives sideways (Mecanum lateral motion, yaw 0) 420 mm along the seam, so the arm
# sweeps the same +-220 mm relative to its base as in case 1a and the two cases differ by the
# platform's motion only.
name: case1_straight_860
description: "Paper case 1b: 860 mm straight seam, 72 s, platform moving 420 mm sideways"
mount:
  offset: [0.125, 0.0]
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.40, 0.58]
  y: [-0.46, 0.46]
seam:
  type: line
  start: [0.485, -0.43]
  end: [0.485, 0.43]
torch:
  work_angle_deg: 90
  travel_angle_deg: 0
timing:
  duration: 72.0          # s, from the paper (11.9 mm/s)
  max_acceleration: 0.02  # m/s^2 [E]
  max_jerk: 0.2           # m/s^3 [E]
platform:
  motion: line
  path: [[0.0, -0.21], [0.0, 0.21]]
  yaw_deg: 0
  max_acceleration: 0.02  # m/s^2 [E]
  max_jerk: 0.2           # m/s^3 [E]
baseline:
  knots: 25
