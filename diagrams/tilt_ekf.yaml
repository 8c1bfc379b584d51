# The nominal flight (diagrams/tilt_nominal.yaml) flown on estimated state: an IMU (400 Hz,
# ICM-42688-P noise) and motion capture (100 Hz, 1 mm / 0.2°, 10 ms latency) feed an
# error-state EKF; the NMPC reads its estimate and its estimated external force is cancelled in
# the force command (offset-free). Not in the report: its future work (docs/results.md).
name: tilt_ekf
random_seed: 0
simulation_duration: 25.0
# The integrator stops at every IMU sample (2.5 ms) anyway: fixed 2.5 ms RK2 steps are as
# accurate there as the default error-controlled RK3 (measured on tilt_ekf: positions at most
# 42 µm apart over the flight, 1.5 µm at 20 s) and need one evaluation of the plant chain less
# per step (4.3 s → 3.6 s of wall time with rti).
simulator: {integration_scheme: runge_kutta2, use_error_control: false, max_step_size: 0.0025}
tilt:
  wind: {mode: none}
  # As tilt_nominal.yaml: input cost about the hover wrench (docs/corrections.md), but the
  # report's controller without the terminal weight P (R14), as the filter was measured.
  nmpc: {solver: snopt, input_target: hover, obstacles: {enabled: true}}
  # Sensor and filter defaults: docs/sources.md#estimation; every field: docs/formats.md.
  estimation: {mode: ekf}
