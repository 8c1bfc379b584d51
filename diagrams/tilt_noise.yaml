# Gaussian wind (report §3.1.2): zero mean, σ = 0.2 N per axis, a new sample every 25 ms (seeded),
# on the report's exact waypoints and timing, with the NMPC's obstacle constraints on (see
# diagrams/tilt_nominal.yaml).
name: tilt_noise
random_seed: 42
simulation_duration: 25.0
tilt:
  wind: {mode: gaussian, sigma_n: 0.2, period_s: 0.025}
  # The report's NMPC (eq. 7, N = 5, its Q and R) with two documented choices
  # (docs/corrections.md): the input cost about the hover wrench (R5: the authors' code's zero
  # target leaves a steady thrust deficit), and eq. (7)'s terminal weight P as the hover LQR's
  # cost-to-go (R14: without P the z error decays with a ~10 s time constant, so the climb over
  # the sill is still felt 7 s later). --input-target zero --terminal-cost none fly the report's
  # controller as the authors coded it.
  nmpc: {solver: snopt, input_target: hover, terminal_cost: lqr, obstacles: {enabled: true}}
