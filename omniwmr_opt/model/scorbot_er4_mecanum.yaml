# Default robot model: SCORBOT ER-IV arm with a welding torch on a 4-wheel Mecanum platform.
# SI units throughout (m, kg, kg*m^2, N*m, rad, rad/s) unless a key says otherwise (*_deg).
# Source tags: [V] read in the cited source, [D] derived from [V] numbers, [E] engineering estimate.
# "parameters.md" is shared/reference/parameters.md of the project; section numbers refer to it.
name: scorbot_er4_on_mecanum
gravity: 9.81                     # m/s^2, standard gravity

arm:
  # Standard DH, Rz(theta)Tz(d)Tx(a)Rx(alpha); theta_i = q_i + theta_offset_i  [V] parameters.md 1a (USNA ScorDHtable.m)
  dh:
    - {d: 0.349,    a: 0.016, alpha: 1.5707963267948966, theta_offset: 0.0}                 # base
    - {d: 0.0,      a: 0.221, alpha: 0.0,                theta_offset: 0.0}                 # shoulder
    - {d: 0.0,      a: 0.221, alpha: 0.0,                theta_offset: 0.0}                 # elbow
    - {d: 0.0,      a: 0.0,   alpha: 1.5707963267948966, theta_offset: 1.5707963267948966}  # pitch (q4 + pi/2)
    - {d: 0.145125, a: 0.0,   alpha: 0.0,                theta_offset: 0.0}                 # roll; d5 = wrist centre to flange
  # Travel: manual spec table [V] parameters.md 1b; mapping of its signs onto our DH angles [E]
  # (q2 > 0 raises the upper arm; q3 < 0 is elbow-up; q4 = 0 has the wrist in line with the forearm).
  position_limits_deg:
    - [-155.0, 155.0]
    - [-35.0, 130.0]
    - [-130.0, 130.0]
    - [-130.0, 130.0]
    - [-570.0, 570.0]
  speed_limits_deg_s: [20.0, 26.3, 26.3, 83.0, 106.0]   # effective speeds, datasheet [V*] parameters.md 1b
  drives:
    motor_stall_torque: 0.106     # N*m, 15 oz*in peak  [V] manual, parameters.md 1c
    efficiency: 0.6               # gear-train efficiency  [E] parameters.md 1c suggests 0.5-0.7
    # total motor-to-joint ratios [D] parameters.md 1c: 127.1*5, 127.1*3.6, 127.1*3.6, 65.5*23/12, 65.5*23/12
    gear_ratios: [635.5, 457.56, 457.56, 125.54, 125.54]
    # Pitch/roll are a bevel differential of motors 4 and 5 [V] 1a: tau_pitch = tau_m4 - tau_m5,
    # tau_roll = tau_m4 + tau_m5 (per motor, joint side). Limiting each joint to one motor's torque keeps
    # both motors within their limit whatever the other joint needs (conservative).
    differential_joints: [4, 5]
  # Links in their joint frames J_i = DH frame (i-1) * Rz(theta_i): origin on joint i's axis, z along it,
  # x along the common normal toward joint i+1 (the URDF link frame). com in m, inertia about the CoM
  # in J_i axes [ixx, iyy, izz, ixy, ixz, iyz] kg*m^2.
  # Masses, CoMs, inertias: AnagramaUPP CAD URDF [V] parameters.md 1d; its frames re-expressed in J_i [E].
  # The CAD set totals 7.746 kg with the gripper; the 3.054 kg the manual's 10.8 kg adds is put as five
  # motor point masses of 0.6108 kg [D] at the motor places [E] (parameters.md 1d "suggested default").
  base:                            # fixed to the deck at the mount; frame = mount frame (z up)
    mass: 5.644
    com: [0.0006, 0.0, 0.0861]
    inertia: [0.0316, 0.0316, 0.0269, 0.0, 0.0, 0.0]
  links:
    - name: body                   # turret, rotates with q1; J_1 z-axis = base axis
      mass: 0.761
      com: [-0.0393, 0.0, 0.0746]
      inertia: [0.00625, 0.00575, 0.00806, 0.0, 0.00099, 0.0]
    - name: upper_arm
      mass: 0.451
      com: [0.1054, 0.0, 0.0162]
      inertia: [0.00140, 0.00281, 0.00377, 0.0, 0.0, 0.0]
    - name: forearm
      mass: 0.335
      com: [0.1036, 0.0, 0.0125]
      inertia: [0.00095, 0.00180, 0.00252, 0.0, 0.0, 0.0]
    - name: wrist                  # pitch housing; the approach axis is -y of J_4
      mass: 0.440
      com: [0.0, -0.0850, 0.0]
      inertia: [0.00154, 0.00092, 0.00072, 0.0, 0.0, 0.0]
    - name: flange                 # roll flange with the gripper adapter; z of J_5 is the approach axis
      mass: 0.115
      com: [0.0, 0.0, 0.120]
      inertia: [0.00005, 0.00005, 0.00002, 0.0, 0.0, 0.0]   # [E] CAD gives only a 0.01 placeholder
  motors:                          # point masses [E]: M1 in the base, M2/M3 on the turret behind the shoulder, M4/M5 on the upper arm near the shoulder
    - {frame: base, mass: 0.6108, position: [-0.06, 0.0, 0.10]}
    - {frame: 1, mass: 0.6108, position: [-0.07, 0.05, 0.30]}
    - {frame: 1, mass: 0.6108, position: [-0.07, -0.05, 0.30]}
    - {frame: 2, mass: 0.6108, position: [0.04, 0.0, 0.06]}
    - {frame: 2, mass: 0.6108, position: [0.04, 0.0, -0.06]}
  reach_margin: 0.01             # m, keep the wrist centre this far inside the two-link annulus [E]

torch:
  # Straight GMAW torch on the roll flange, along the approach axis (z of J_5); the TCP lies on the roll
  # axis, so roll does not move it.  parameters.md 4 caution: model it as a 0.5-1 kg tool [E].
  mass: 0.8                        # kg [E]
  com_from_flange: 0.06            # m along the approach axis [E]
  inertia: [0.00113, 0.00113, 0.0001]  # kg*m^2 about its CoM (transverse, transverse, axial): rod m*L^2/12, L = 0.13 m [D from E]
  tcp_from_flange: 0.13            # m, flange to wire tip incl. 15 mm stick-out [E] (stick-out 10-20 mm [V] parameters.md 4)
  rated_payload: 1.0               # kg incl. gripper [V] manual, parameters.md 1b

platform:
  # Suggested default platform for the SCORBOT [E] parameters.md 2e.
  chassis_mass: 30.0               # kg, without wheels [E]
  footprint: [0.60, 0.45]          # m, length (x) x width (y) [E]
  chassis_inertia_z: 1.40625       # kg*m^2, m(L^2+W^2)/12 [D from E]
  chassis_inertia_xy: [0.5625, 0.95625]  # kg*m^2 about x and y, 0.60x0.45x0.15 m box: m(W^2+H^2)/12, m(L^2+H^2)/12 [D from E]
  chassis_com: [0.0, 0.0, 0.15]    # m above the ground, platform frame [E]
  deck_height: 0.25                # m, deck top above the ground, where the arm base sits [E]
  wheel_radius: 0.076              # m [E] parameters.md 2e
  lx: 0.25                         # m, half wheelbase (x) [E] parameters.md 2e
  ly: 0.20                         # m, half track (y) [E] parameters.md 2e
  wheel_mass: 1.5                  # kg each [E] parameters.md 2e
  wheel_spin_inertia: 0.003        # kg*m^2 about the axle [E] parameters.md 2e
  wheel_width: 0.05                # m, for the wheels' transverse inertia [E]
  rolling_resistance: 0.025        # C_rr, resistance force / normal load [E] parameters.md 2c (0.02-0.03)
  viscous_damping: 0.01            # N*m*s/rad per wheel [E] parameters.md 2c
  smooth_sign_speed: 0.01          # rad/s; tanh(omega/this) replaces sign(omega) near rest [E]: small against
                                   # welding wheel speeds (0.08-0.16 rad/s), smooth enough for the optimizer
  wheel_torque_limit: 12.0         # N*m per wheel, gear-motor peak [E]
  wheel_speed_limit: 10.0          # rad/s per wheel [E]
  mount_bounds:                    # where the arm base may be bolted, platform frame (m) [E: deck minus the base's radius]
    x: [-0.22, 0.22]
    y: [-0.15, 0.15]

mount_offset: [0.125, 0.0]         # m, arm base on the deck, platform frame; 0.125 m toward the front as in the seed paper
