# yaml-language-server: $schema=../../problems/problem.schema.json
# A long seam for the speed work (issue 25): a 10 m straight butt weld at 10 mm/s (1000 s of welding),
# 300 collocation intervals, the platform path given. Geometry [E]: case 1b's plates, height, torch and
# mount, stretched to 10 m; the platform drives sideways (Mecanum lateral motion, yaw 0) 9.58 m along
# the seam, so the arm sweeps +-210 mm relative to its base, as in case 1b (case1_straight_860).
name: long_straight_10m
description: "10 m straight seam at 10 mm/s, platform path given, 300 intervals (speed benchmark)"
mount:
  offset: [0.125, 0.0]
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.40, 0.58]
  y: [-5.05, 5.05]
seam:
  type: line
  start: [0.485, -5.0]
  end: [0.485, 5.0]
torch:
  work_angle_deg: 90
  travel_angle_deg: 0
timing:
  travel_speed: 0.01      # m/s [E]: 1000 s
  max_acceleration: 0.02  # m/s^2 [E]
  max_jerk: 0.2           # m/s^3 [E]
platform:
  motion: line
  path: [[0.0, -4.79], [0.0, 4.79]]
  yaw_deg: 0
  max_acceleration: 0.02  # m/s^2 [E]
  max_jerk: 0.2           # m/s^3 [E]
baseline:
  knots: 81
solver:
  nodes: 300
