# Gaussian wind (report §3.1.2): zero mean, σ = 0.2 N per axis, a new sample every 25 ms (seeded),
# on the report's exact waypoints and timing, with the NMPC's obstacle constraints on (see
# diagrams/tilt_nominal.yaml).
name: tilt_noise
random_seed: 42
simulation_duration: 25.0
tilt:
  wind: {mode: gaussian, sigma_n: 0.2, period_s: 0.025}
  # Input cost about the hover wrench, not zero (docs/corrections.md): the authors' code's zero
  # target leaves a steady thrust deficit, and with it the constant-wind peak error is 10.5 cm
  # instead of 9.5 cm (> 10 cm).
  # Run with --input-target zero for the authors' code's behaviour.
  nmpc: {solver: snopt, input_target: hover, obstacles: {enabled: true}}
