# Constant wind (report §3.1.1): [2.5, 2.5, 0] N on the body, unknown to the NMPC, on the
# report's exact waypoints and timing, with the NMPC's obstacle constraints on (see
# diagrams/tilt_nominal.yaml).
name: tilt_wind
random_seed: 0
simulation_duration: 25.0
tilt:
  wind: {mode: constant, constant_force_n: [2.5, 2.5, 0.0]}
  # Input cost about the hover wrench, not zero (docs/corrections.md): the authors' code's zero
  # target leaves a steady thrust deficit, and with it the constant-wind peak error is 10.5 cm
  # instead of 9.5 cm (> 10 cm).
  # Run with --input-target zero for the authors' code's behaviour.
  nmpc: {solver: snopt, input_target: hover, obstacles: {enabled: true}}
