# Nominal tilting-quadrotor flight (report §3): NMPC, ground and ceiling effect, no wind, on the
# report's exact waypoints and timing (§1.3), with the NMPC's obstacle constraints on.
#
# Tracked exactly, this path puts the collision cylinder (r 0.28 m, h 0.05 m) 9.2 cm into the
# window sill at t = 8.35 s and 5 mm into the floor at t = 3.25 s (diagrams/tilt_seed_path.yaml
# flies it without obstacle rows and collides). Here the NMPC keeps the cylinder 3 cm clear of
# every obstacle at each predicted stage (docs/architecture.md, the OCP's obstacle rows) and so
# leaves the reference near the floor and the sill. The edited waypoint set that avoids the
# problem by moving the path is diagrams/tilt_clearance_path.yaml.
name: tilt_nominal
random_seed: 0
simulation_duration: 25.0
tilt:
  wind: {mode: none}
  # The report's NMPC (eq. 7, N = 5, its Q and R) with two documented choices
  # (docs/corrections.md): the input cost about the hover wrench (R5: the authors' code's zero
  # target leaves a steady thrust deficit), and eq. (7)'s terminal weight P as the hover LQR's
  # cost-to-go (R14: without P the z error decays with a ~10 s time constant, so the climb over
  # the sill is still felt 7 s later). --input-target zero --terminal-cost none fly the report's
  # controller as the authors coded it.
  nmpc: {solver: snopt, input_target: hover, terminal_cost: lqr, obstacles: {enabled: true}}
