# yaml-language-server: $schema=problem.schema.json
# A 1 m straight fillet along the edge of a long plate, with no platform path: the arm cannot reach
# the whole seam from one pose (its reach is 0.44 m from the shoulder), so the platform must drive
# along the plate, and where it drives is left to the tool's automatic placement. Geometry [E]: the
# plate top at the paper's 0.32 m, the seam 50 mm in from the plate's edge, welded at 10 mm/s.
name: long_seam_auto_platform
description: "1 m straight seam along a long plate; platform placed automatically"
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.40, 0.70]
  y: [-0.70, 0.70]
seam:
  type: line
  start: [0.45, -0.5]
  end: [0.45, 0.5]
torch:
  work_angle_deg: 90
  travel_angle_deg: 0
timing:
  travel_speed: 0.01       # m/s [E]
  max_acceleration: 0.02   # m/s^2 [E]
  max_jerk: 0.2            # m/s^3 [E]
limits:
  keepout_clearance: 0.02
