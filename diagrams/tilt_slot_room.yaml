# A room of the user's own (tilt.room): 10 × 6 × 3 m, divided at x = 5 m by a wall with a
# vertical slot 0.9 m wide and 2.2 m tall (y in [2.5, 3.4] m, z in [0.4, 2.6] m). The slot is
# narrower than the vehicle's span (rotor tips at 0.59 m: 1.18 m) but wider than the report's
# collision cylinder (r 0.28 m), which this scenario flies, level, along y = 3 m: 0.12 m clear
# of the slot's north edge (off the slot's centre line, so that the nearest edge is never a
# tie that rounding would decide). The NMPC's obstacle rows keep it at least 3 cm clear. The room's box also bounds the NMPC's
# positions and sets the ceiling effect's height (3 m).
name: tilt_slot_room
random_seed: 0
simulation_duration: 25.0
tilt:
  room:
    size_m: [10.0, 6.0, 3.0]
    walls:
      - {name: divider_south, min_corner_m: [5.0, 0.0, 0.0], max_corner_m: [5.0, 2.5, 3.0]}
      - {name: divider_north, min_corner_m: [5.0, 3.4, 0.0], max_corner_m: [5.0, 6.0, 3.0]}
      - {name: slot_sill, min_corner_m: [5.0, 2.5, 0.0], max_corner_m: [5.0, 3.4, 0.4]}
      - {name: slot_lintel, min_corner_m: [5.0, 2.5, 2.6], max_corner_m: [5.0, 3.4, 3.0]}
    window: {name: slot, min_corner_m: [5.0, 2.5, 0.4], max_corner_m: [5.0, 3.4, 2.6]}
    target_m: [8.5, 3.0, 1.2]
    transparent_boundaries: [south_wall, ceiling]
  planner:
    waypoints_m: [[1.5, 3.0, 1.2], [3.5, 3.0, 1.4], [5.0, 3.0, 1.5], [6.5, 3.0, 1.4], [8.5, 3.0, 1.2]]
    waypoint_times_s: [0.0, 5.0, 10.0, 15.0, 20.0]
  wind: {mode: none}
  nmpc: {solver: snopt, input_target: hover, terminal_cost: lqr, obstacles: {enabled: true}}
