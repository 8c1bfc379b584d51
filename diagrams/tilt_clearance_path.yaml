# The edited, clearance-aware waypoints (the headline path before obstacle constraints): the report's
# nominal flight, NMPC without obstacle rows, reference shape. Kept as it was.
#
# Clearance-aware waypoints: the report's own path (diagrams/tilt_seed_path.yaml) puts the
# collision cylinder (r 0.28 m, h 0.05 m) 9.2 cm into the window sill at t = 8.35 s and 5 mm
# into the floor at t = 3.25 s if tracked exactly. Here waypoint 2 is raised from z 0.35 to
# 0.46 m and the window waypoint moved from [5.0, 6.0, 2.8] to [4.9, 5.8, 2.9]: the path still
# dips into the ground-effect zone (z min 0.129 m < 2ρ = 0.28 m at 3.15 s) and the
# ceiling-effect zone (z max 3.83 m at 13.9 s), and the cylinder keeps ≥ 6.5 cm everywhere
# (window sill 6.5 cm at 8.4 s, wall 2 7.7 cm at 1.3 s, floor 7.9 cm at 3.15 s).
name: tilt_clearance_path
random_seed: 0
simulation_duration: 25.0
tilt:
  planner:
    waypoints_m:
      - [2.0, 2.0, 1.5]
      - [4.3, 2.5, 0.46]
      - [4.9, 5.8, 2.9]
      - [6.5, 8.5, 3.75]
      - [9.0, 9.0, 1.0]
  wind: {mode: none}
  # Input cost about the hover wrench, not zero (docs/corrections.md): the authors' code's zero
  # target leaves a steady thrust deficit, and with it the constant-wind peak error is 10.5 cm
  # instead of 9.5 cm (> 10 cm).
  # Run with --input-target zero for the authors' code's behaviour.
  nmpc: {solver: snopt, input_target: hover}
