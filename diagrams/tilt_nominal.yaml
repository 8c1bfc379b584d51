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
  # Input cost about the hover wrench, not zero (docs/corrections.md): the authors' code's zero
  # target leaves a steady thrust deficit, and with it the constant-wind peak error is 10.5 cm
  # instead of 9.5 cm (> 10 cm).
  # Run with --input-target zero for the authors' code's behaviour.
  nmpc: {solver: snopt, input_target: hover, obstacles: {enabled: true}}
