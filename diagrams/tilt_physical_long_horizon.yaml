# diagrams/tilt_physical.yaml with a 4× longer horizon and no terminal weight P: N = 20 at
# Ts = 25 ms (0.5 s instead of 0.125 s). The obstacle rows then see a wall 0.5 s ahead instead of
# 0.125 s, so the vehicle turns earlier and more gently (docs/results.md, "Obstacle-aware
# NMPC"); each solve costs about 4× as much. Without P the longer horizon is the other way to a
# shorter memory of a push (z time constant 2.2 s, against 10 s at N = 5 without P).
name: tilt_physical_long_horizon
random_seed: 0
simulation_duration: 25.0
tilt:
  wind: {mode: none}
  safety: {vehicle_shape: physical}
  nmpc: {solver: snopt, input_target: hover, horizon: 20, obstacles: {enabled: true}}
