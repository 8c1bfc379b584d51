# Robustness campaign of the illumination-tracking MPC (40 runs, 38 distinct, of 15 s each).
# Not a scenario file: run it with  python scripts/campaign.py diagrams/campaign_illumination.yaml
# The illumination run has nothing random and no plant-only mismatch, so the axes here are the
# start state, the car's speed and the road's curvature (generic `values` overrides), and the
# constraint mode. Identical variations (speed 5 m/s, mode exact = the base) run once.
campaign: illumination
description: >-
  Constrained illumination tracking (diagrams/illumination_constrained.yaml): start offsets of
  ±4 m horizontally and −1.5/+0.5 m in height, car speeds 2–8 m/s, curved roads, and the three
  constraint modes. Success = the run completed (no ground contact, finite state).
scenario: illumination_constrained.yaml
groups:
  - name: initial_offsets                 # 27: crossed offsets of the start position
    # +0.5 m at most: level at 5.5 m the footprint's far edge gets 240 lx < E0, a start that
    # already violates the constraint (the scenario check rejects it)
    initial_offset_m: {dx_m: [-4.0, 0.0, 4.0], dy_m: [-4.0, 0.0, 4.0], dz_m: [-1.5, 0.0, 0.5]}
  - name: road_speed                      # 7
    values: {illumination.road.speed_m_s: [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]}
  - name: road_curvature                  # 3: gentle left, a straight then a tight left, right
    values:
      illumination.road.segments:
        - [{length_m: 1000.0, curvature_1_per_m: 0.005}]
        - [{length_m: 30.0, curvature_1_per_m: 0.0}, {length_m: 1000.0, curvature_1_per_m: 0.02}]
        - [{length_m: 1000.0, curvature_1_per_m: -0.01}]
  - name: modes                           # 3: exact, the paper's bounds, unconstrained
    values: {illumination.mpc.mode: [exact, paper, none]}
