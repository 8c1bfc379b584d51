# diagrams/tilt_physical.yaml under the constant wind [2.5, 2.5, 0] N of the report (§3.1.1),
# with the ForceDisturbanceObserver on (offset-free; without it the steady 7–8 cm offset of the
# report's controller pushes the airframe towards the walls it passes).
name: tilt_physical_wind
random_seed: 0
simulation_duration: 25.0
tilt:
  wind: {mode: constant, constant_force_n: [2.5, 2.5, 0.0]}
  safety: {vehicle_shape: physical}
  nmpc: {solver: snopt, input_target: hover, obstacles: {enabled: true}}
  disturbance_observer: {enabled: true, gain: 0.1}
