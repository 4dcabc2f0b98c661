# Closed-loop simulation settings (omniwmr-opt simulate; override any of them with --settings FILE.yaml).
#
# Gains rule (every controller, every joint j): a critically damped second-order error response
# (zeta = 1) of natural frequency w_j = 2 pi f_j.
#   fixed-base, feedforward (independent joint PD):   Kp_j = w_j^2 m_j,  Kd_j = 2 zeta w_j m_j,
#       m_j = 1 / (M^-1)_jj of the coupled mass matrix M at the plan's first sample: the inertia joint j
#       moves with every other joint free (for the arm joints practically the arm's own, which a
#       fixed-base model knows too; for x, y, yaw the whole robot's). Not M_jj (the others locked): the
#       model has no rotor inertia behind the gears, the shoulder and wrist are 7-8x lighter with the
#       other joints free, and gains on M_jj make the 1 kHz loop unstable on the case 2 baseline
#       (largest eigenvalue of T M^-1 Kd 2.58 > 2 at t = 12.5 s);
#   computed-torque (acceleration gains, the mass matrix applied at every step): Kp_j = w_j^2, Kd_j = 2 zeta w_j.
# With the model exact, computed torque's error obeys e'' + 2 zeta w e' + w^2 e = 0.
# The bandwidths are engineering choices [E]: 5 Hz on a small DC-servo arm joint at a 1 kHz loop, 2 Hz on
# a 40 kg wheeled base.
control_rate: 1000.0        # Hz, torques held constant between control ticks (zero-order hold)
timestep: 0.00025           # s, MuJoCo integration step (RK4); must divide the control period
record_rate: 20.0           # Hz, rows of tracking.csv (the metrics and the figure use every control tick)
zeta: 1.0
arm_bandwidth_hz: [5.0, 5.0, 5.0, 5.0, 5.0]    # q1..q5
platform_bandwidth_hz: [2.0, 2.0, 2.0]         # x, y, yaw
divergence:                 # stop and report a divergence when a tracking error exceeds these (or when an
  joint_error_rad: 0.5      # actuator chatters between its limits for 20 ticks: a saturated unstable loop)
  platform_error_m: 0.2
  joint_rate_error_rad_s: 1.0
  platform_rate_error_m_s: 0.2
plan_check:                 # a plan must belong to the problem: its tip on the seam, its duration the seam's
  seam_distance_m: 0.005
  duration_rel: 0.001
disturbances:               # against the nominal run; each off at 0
  torch_mass_error: 0.0     # the real torch's mass and inertia are (1 + this) x the model's (0.2: 20 % heavier);
                            # the plan and every controller keep the model's
  control_delay_ticks: 0    # torques act this many control ticks after the measurement they come from
  encoder_noise_rad: 0.0    # standard deviation of white noise on each measured arm joint angle (rates exact)
  seed: 0                   # of the encoder noise
