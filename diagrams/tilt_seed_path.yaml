# The report's exact reference path (waypoints of §1.3, times linspace(0, 20, 5), 5 s hold),
# nominal conditions. Kept to show what the report does not: tracked closely, the collision
# cylinder (r 0.28 m, h 0.05 m) touches the window sill near t = 8.3 s (the path crosses y = 5
# only 9 cm above the sill) and grazes the floor at t ≈ 3.25 s (the path dips to 4.5 cm).
# The run stops at the first contact; see diagrams/tilt_nominal.yaml for the safe variant.
name: tilt_seed_path
random_seed: 0
simulation_duration: 25.0
tilt:
  # The opt-in that lets a scenario fly into an obstacle on purpose, to show the collision.
  planner: {fly_into_obstacles: true}
  wind: {mode: none}
  # Input cost about the hover wrench, not zero (docs/corrections.md): the authors' code's zero
  # target leaves a steady thrust deficit, and with it the constant-wind peak error is 10.5 cm
  # instead of 9.5 cm (> 10 cm).
  # Run with --input-target zero for the authors' code's behaviour.
  nmpc: {solver: snopt, input_target: hover}
