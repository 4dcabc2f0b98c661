# yaml-language-server: $schema=../../problems/problem.schema.json
# A test job of three seams on case 1's fixture (plates' top at 0.32 m, platform standing at the origin):
# a straight seam, a corner read from CSV (its collinear and repeated CAD points are merged), a half arc.
name: job_bracket
description: "three seams: line, CSV corner, arc"
mount:
  offset: [0.125, 0.0]
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.40, 0.58]
  y: [-0.25, 0.25]
seams:
  - name: front
    seam: {type: line, start: [0.485, -0.22], end: [0.485, -0.05]}
    torch: {work_angle_deg: 90, travel_angle_deg: 0}
    timing: {duration: 30.0, max_acceleration: 0.02, max_jerk: 0.2}
    platform: {motion: stationary, path: [[0.0, 0.0]], yaw_deg: 0}
  - name: corner
    seam: {type: csv, file: job_corner.csv}
    torch: {work_angle_deg: 80, travel_angle_deg: 10}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
    platform: {motion: stationary, path: [[0.0, 0.0]], yaw_deg: 0}
  - seam: {type: arc, center: [0.47, 0.15], radius: 0.03, start_angle_deg: -90, sweep_deg: 180}
    torch: {work_angle_deg: 90, travel_angle_deg: -5}
    timing: {duration: 20.0, max_acceleration: 0.02, max_jerk: 0.2}
    platform: {motion: stationary, path: [[0.0, 0.0]], yaw_deg: 0}
transit:
  lift_height: 0.04
  retract_distance: 0.05
  min_duration: 2.0
  max_duration: 15.0
  nodes: 12
  limits:
    joint_speed_deg_s: [10, 12, 12, 40, 50]
    joint_acceleration_deg_s2: [20, 20, 20, 45, 45]
    platform_speed: 0.15
    yaw_rate_deg_s: 20
    yaw_jerk_deg_s3: 90
solver:
  weights: {time: 0.5}
