# yaml-language-server: $schema=problem.schema.json
# The zig-zag weldment of case 2b welded by a UR5 (6 axes, from its URDF) on the same Mecanum platform,
# mounted where the SCORBOT is in case 2b, with no platform path: the platform is placed automatically
# (every side and heading of the workpiece screened, the promising ones optimized).
# Chosen here [E]: the arm, the torch (0.15 m from the flange along its axis, 0.8 kg), the reach margin;
# the rest as in case2_zigzag_offset.
name: ur5_placed
description: "Case 2b's zig-zag seam welded by a UR5 on an automatically placed Mecanum platform"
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
  duration: 50.0           # s, as case 2 (12 mm/s average)
  max_acceleration: 0.02   # m/s^2 [E]
  max_jerk: 0.2            # m/s^3 [E]
limits:
  keepout_clearance: 0.02
baseline:
  knots: 41
