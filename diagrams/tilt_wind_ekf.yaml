# Constant wind [2.5, 2.5, 0] N (as diagrams/tilt_wind.yaml) flown on estimated state: the EKF
# estimates the wind as an external force and its cancellation makes the NMPC offset-free,
# where the report's controller keeps a steady error of about 8 cm (docs/results.md).
name: tilt_wind_ekf
random_seed: 0
simulation_duration: 25.0
# The integrator stops at every IMU sample (2.5 ms) anyway: fixed 2.5 ms RK2 steps are as
# accurate there as the default error-controlled RK3 (measured on tilt_ekf: positions at most
# 42 µm apart over the flight, 1.5 µm at 20 s) and need one evaluation of the plant chain less
# per step (4.3 s → 3.6 s of wall time with rti).
simulator: {integration_scheme: runge_kutta2, use_error_control: false, max_step_size: 0.0025}
tilt:
  wind: {mode: constant, constant_force_n: [2.5, 2.5, 0.0]}
  # As tilt_nominal.yaml: input cost about the hover wrench (docs/corrections.md), but the
  # report's controller without the terminal weight P (R14), as the filter was measured.
  nmpc: {solver: snopt, input_target: hover, obstacles: {enabled: true}}
  estimation: {mode: ekf}
