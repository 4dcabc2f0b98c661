# yaml-language-server: $schema=problem.schema.json
# A weld job: the four fillets round the foot of a rectangular bracket standing on a plate, welded
# clockwise (seen from above), the torch leaning away from the bracket wall at a 45 deg work angle.
# The arm reaches 0.44 m from its shoulder: from any one side of the plate it reaches the seam on that
# side, not the far one, so the platform drives round the plate between seams. Every number is an
# estimate [E]: a 100 x 300 x 40 mm bracket on a 220 x 440 mm plate with its top at the paper's 0.32 m,
# seams stopping 10 mm short of the bracket's corners, welded at 10 mm/s; the torch lifts 60 mm (over
# the 40 mm bracket) between seams.
name: bracket_four_fillets
description: "Four fillets round a rectangular bracket: weld, lift, drive round, weld"
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.40, 0.62]
  y: [-0.22, 0.22]
seams:
  - name: west
    seam: {type: line, start: [0.46, -0.14], end: [0.46, 0.14]}
    torch: {work_angle_deg: 45, travel_angle_deg: 0}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
  - name: north
    seam: {type: line, start: [0.47, 0.15], end: [0.55, 0.15]}
    torch: {work_angle_deg: 45, travel_angle_deg: 0}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
  - name: east
    seam: {type: line, start: [0.56, 0.14], end: [0.56, -0.14]}
    torch: {work_angle_deg: 45, travel_angle_deg: 0}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
  - name: south
    seam: {type: line, start: [0.55, -0.15], end: [0.47, -0.15]}
    torch: {work_angle_deg: 45, travel_angle_deg: 0}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
transit:
  lift_height: 0.06        # m over the plate: clears the 40 mm bracket [E]
  retract_distance: 0.09   # m along the 45 deg torch axis: rises 64 mm [E]
  max_duration: 20.0       # s per transit [E]
limits:
  keepout_clearance: 0.02
solver:
  nodes: 30
  weights:
    time: 0.01            # 1/s: 10 s of transit weigh as much as 10 % of a torque limit [E]
