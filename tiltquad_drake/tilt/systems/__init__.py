"""The tilting quadrotor's physical blocks, one LeafSystem per module: plant, rotor wrench,
Voliro allocator, aerodynamic effects, wind, planner, safety monitor, sensors and observers."""
