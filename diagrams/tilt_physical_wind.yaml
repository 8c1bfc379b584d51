# diagrams/tilt_physical.yaml under the constant wind [2.5, 2.5, 0] N of the report (§3.1.1),
# with the ForceDisturbanceObserver on (offset-free: 0.05 cm at 20 s; without it the NMPC keeps
# a steady 2.5 cm offset downwind, 7–8 cm without the terminal weight, and pushes the airframe
# towards the walls it passes).
name: tilt_physical_wind
random_seed: 0
simulation_duration: 25.0
tilt:
  wind: {mode: constant, constant_force_n: [2.5, 2.5, 0.0]}
  safety: {vehicle_shape: physical}
  # The report's NMPC (eq. 7, N = 5, its Q and R) with two documented choices
  # (docs/corrections.md): the input cost about the hover wrench (R5: the authors' code's zero
  # target leaves a steady thrust deficit), and eq. (7)'s terminal weight P as the hover LQR's
  # cost-to-go (R14: without P the z error decays with a ~10 s time constant, so the climb over
  # the sill is still felt 7 s later). --input-target zero --terminal-cost none fly the report's
  # controller as the authors coded it.
  nmpc: {solver: snopt, input_target: hover, terminal_cost: lqr, obstacles: {enabled: true}}
  disturbance_observer: {enabled: true, gain: 0.1}
