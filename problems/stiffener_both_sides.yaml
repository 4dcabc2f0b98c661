# yaml-language-server: $schema=problem.schema.json
# A weld job: the two fillets that join a stiffener (a 10 mm rib standing along the plate) to its plate,
# one on each side of the rib. The torch leans away from the rib at a 45 deg work angle, so each
# fillet can only be welded from its own side of the plate: after the first seam the platform drives
# round the plate's end to the other side. Every number is an estimate [E]: a 150 x 600 mm plate with
# its top at the paper's 0.32 m, a 50 mm tall rib along its middle, seams 400 mm long welded at 10 mm/s;
# the torch lifts 70 mm (over the rib) between the seams.
name: stiffener_both_sides
description: "Both fillets of a stiffener: weld one side, drive round the plate, weld the other"
workpiece:
  height: 0.32
  thickness: 0.008
  x: [0.40, 0.55]
  y: [-0.30, 0.30]
seams:
  - name: west side
    seam: {type: line, start: [0.47, -0.2], end: [0.47, 0.2]}
    torch: {work_angle_deg: 45, travel_angle_deg: 0}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
  - name: east side
    seam: {type: line, start: [0.48, 0.2], end: [0.48, -0.2]}
    torch: {work_angle_deg: 45, travel_angle_deg: 0}
    timing: {travel_speed: 0.01, max_acceleration: 0.02, max_jerk: 0.2}
transit:
  lift_height: 0.07        # m over the plate: clears the 50 mm rib [E]
  retract_distance: 0.10   # m along the 45 deg torch axis: rises 71 mm [E]
  max_duration: 30.0       # s [E]
  nodes: 30
limits:
  keepout_clearance: 0.02
solver:
  nodes: 30
  weights:
    time: 0.01            # 1/s: 10 s of transit weigh as much as 10 % of a torque limit [E]
