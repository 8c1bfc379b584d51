"""What both vehicles share and nothing vehicle-specific: errors, validation, atomic io, the log
format, YAML loading, the simulation loop and its settings, the vehicle contract, the command
line, progress bars, plotting conventions, the QP program and the controllers' failure policy.

Nothing here imports a vehicle package; the registry (:mod:`tiltquad_drake.vehicles`) is asked.
"""
