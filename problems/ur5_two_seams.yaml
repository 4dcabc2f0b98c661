# yaml-language-server: $schema=problem.schema.json
# A weld job with an arm from its URDF: a UR5 (6 axes) on the Mecanum platform welds two fillets on the
# zig-zag plate of ur5_zigzag: a seam along the plate's near edge while the platform drives sideways, then,
# after a torch-off transit (retract, drive 150 mm on, approach), a seam running away from the platform
# with the platform standing still. The arm, the torch and its mount as in ur5_zigzag. Every other number
# is an estimate [E]: seams welded at 10 mm/s, the torch lifted 50 mm between them. The transit limits
# of the joints are the defaults for an arm from its URDF: its own speed limits, each reached in 1 s, that
# acceleration in 0.2 s.
name: ur5_two_seams
description: "A UR5 welds two seams on one plate: along the near edge, lift and drive on, away from the platform"
robot:
  arm:
    urdf: arms/ur5.urdf        # example-robot-data's UR5 (BSD-2-Clause; problems/arms/README.md)
    base_link: base_link
    tip_link: tool0
    tool:
      tip: [0.0, 0.0, 0.15]    # m, torch tip in tool0's frame [E]
      axis: [0.0, 0.0, 1.0]    # out of the torch toward the work, tool0 frame [E]
      mass: 0.8                # kg [E]
      com: [0.0, 0.0, 0.07]    # m [E]
    reach_margin: 0.05         # m/rad: smallest singular value of the tip Jacobian kept [E]
mount:
  offset: [0.125, 0.0]
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.325, 0.50]
  y: [-0.30, 0.30]
seams:
  - name: near edge
    seam: {type: line, start: [0.36, -0.20], end: [0.36, 0.0]}
    torch: {work_angle_deg: 90, travel_angle_deg: 0}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
    platform:
      motion: line
      path: [[-0.125, -0.15], [-0.125, -0.05]]
      yaw_deg: 0
      max_acceleration: 0.02   # m/s^2 [E]
      max_jerk: 0.2            # m/s^3 [E]
  - name: away
    seam: {type: line, start: [0.37, 0.10], end: [0.47, 0.10]}
    torch: {work_angle_deg: 90, travel_angle_deg: 0}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
    platform:
      motion: stationary
      path: [[-0.125, 0.10]]
      yaw_deg: 0
transit:
  lift_height: 0.05        # m over the plate [E]
  retract_distance: 0.06   # m along the vertical torch axis [E]
  max_duration: 20.0       # s [E]
  nodes: 20
limits:
  keepout_clearance: 0.02
baseline:
  knots: 21
solver:
  nodes: 30
  weights:
    time: 0.01            # 1/s: 10 s of transit weigh as much as 10 % of a torque limit [E]
