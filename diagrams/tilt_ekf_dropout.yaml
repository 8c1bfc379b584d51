# diagrams/tilt_ekf.yaml with motion-capture losses: a 0.5 s outage from 8.0 s, while the
# vehicle flies through the window, and 1 % of the other fixes lost at random. The filter runs
# on the IMU and its model through the gap; its 3σ bound grows and shrinks again at the first
# fix after it (docs/results.md).
name: tilt_ekf_dropout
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
  estimation:
    mode: ekf
    motion_capture:
      dropout_probability: 0.01
      gaps: [{start_s: 8.0, duration_s: 0.5}]
