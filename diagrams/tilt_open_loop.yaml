# Open-loop demo: the hover wrench (m·g up) through the real actuator chain, no controller.
# The vehicle holds station at the first waypoint: a check of allocation, rotor model and plant.
name: tilt_open_loop
random_seed: 0
simulation_duration: 10.0
tilt:
  open_loop: true
  wind: {mode: none}
