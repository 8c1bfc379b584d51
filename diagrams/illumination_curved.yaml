# Illumination tracking on a curved road (mode 'exact'): 40 m straight, a 90 deg left arc of
# radius 30 m, a 90 deg right arc of radius 30 m, then straight; otherwise as the constrained run.
# Parameters from the paper's table; what the paper leaves open is chosen and explained in
# docs/sources.md and tiltquad_drake/illumination/{params,scenario}.py.
name: illumination_curved
random_seed: 0            # nothing is random here; recorded for the campaign tools
simulation_duration: 30.0 # s
illumination:
  quadrotor:
    mass_kg: 1.4
    gravity_m_s2: 9.8
    arm_length_m: 0.45
    inertia_kg_m2: [0.0211, 0.0219, 0.0366]
    rotor_inertia_kg_m2: 1.29e-4
    thrust_coefficient_n_s2: 3.1e-5      # b
    drag_coefficient_n_m_s2: 7.5e-6      # d, as printed (d/b = 0.24 m, see params.py)
    linear_drag_kg_s: [0.25, 0.25, 0.25] # not in the paper: chosen here (docs/sources.md)
    attitude_kinematics: exact           # ZYX Euler-rate kinematics (paper: rates = body rates)
    gyroscopic_sign: physical            # the paper's sign contradicts its yaw mix
    max_thrust_n: 47.32                  # paper's u_max[0]: each rotor's w^2 in [0, 381613]
    rotor_limits: true                   # the plant gets what the rotors can produce
  lamp:
    half_angle_deg: 6.0                  # beam angle alpha
    intensity_cd: 10000.0                # I0
    mounting_tilt_deg: 20.0              # forward tilt: spot ahead of the car in cruise
  road:
    start_xy_m: [0.0, 0.0]
    start_heading_deg: 90.0              # +y: the paper's yaw settles at pi/2
    speed_m_s: 5.0
    segments:
      - {length_m: 40.0, curvature_1_per_m: 0.0}
      - {length_m: 47.1238898, curvature_1_per_m: 0.0333333333}   # +90 deg, R = 30 m
      - {length_m: 47.1238898, curvature_1_per_m: -0.0333333333}  # -90 deg, R = 30 m
      - {length_m: 1000.0, curvature_1_per_m: 0.0}
  task:
    min_illuminance_lx: 250.0            # E0
    max_illumination_distance_m: 20.0    # ld_max
    max_horizontal_offset_m: 0.0         # lx
    desired_illumination_distance_m: 1.5 # l_d
  mpc:
    mode: exact
    period_s: 0.05
    prediction_horizon: 20               # P
    control_horizon: 5                   # M
    follow_height_m: 5.0
    follow_behind_m: 0.0
    # chi = [x, xd, y, yd, z, zd, phi, phid, theta, thetad, psi, psid]
    state_weights: [1.0, 0.5, 1.0, 0.5, 4.0, 1.0, 20.0, 2.0, 20.0, 2.0, 2.0, 1.0]
    input_rate_weights: [0.1, 2.0, 2.0, 2.0]
    terminal_weight_scale: 5.0
    attitude_feedforward: true
    u_max: [47.32, 23.66, 23.66, 11.83]  # paper's table, about hover
    u_min: [-47.32, -23.66, -23.66, -11.83]
    input_bounds_about_hover: true
    min_thrust_n: 0.0
    input_limits: rotors                 # the rotors' w^2 limits as well as the box above
    constraint_margin: 0.05
    soft_constraints: true
    slack_weight: 10000.0
    relinearize_yaw_step_deg: 5.0
    osqp_max_iter: 4000
    osqp_eps: 1.0e-4
  # at rest 4.5 m up, 4 m beside and 8 m behind the car, yaw 0
  initial_state: [4.0, 0.0, -8.0, 0.0, 4.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
