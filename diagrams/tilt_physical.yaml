# The report's exact path at the report vehicle's real size: the `physical` collision shape
# (rotor tips at l + ρ = 0.59 m from the centre, 0.12 m high, oriented with the attitude;
# docs/corrections.md, R9), the NMPC's obstacle constraints on, no wind.
#
# The path passes 0.36 m from the end of wall 2 (1.3 s), 4.5 cm above the floor (3.25 s) and
# 9.3 cm above the window sill where it crosses y = 5 (8.6 s): the airframe fits none of them,
# so the NMPC leaves the reference there and keeps the shape 3 cm clear.
name: tilt_physical
random_seed: 0
simulation_duration: 25.0
tilt:
  wind: {mode: none}
  safety: {vehicle_shape: physical}
  # The report's NMPC (eq. 7, N = 5, its Q and R) with two documented choices
  # (docs/corrections.md): the input cost about the hover wrench (R5: the authors' code's zero
  # target leaves a steady thrust deficit), and eq. (7)'s terminal weight P as the hover LQR's
  # cost-to-go (R14: without P the z error decays with a ~10 s time constant, so the climb over
  # the sill is still felt 7 s later). --input-target zero --terminal-cost none fly the report's
  # controller as the authors coded it.
  nmpc: {solver: snopt, input_target: hover, terminal_cost: lqr, obstacles: {enabled: true}}
