"""Illumination tracking: a conventional quadrotor follows a car and lights the road ahead.

After the paper on linear MPC for quadrotor tracking and illumination (``docs/sources.md``).
Data flow, one module per concept::

    GroundVehicle ──pose, velocity──> IlluminationMpc ──u──> EulerQuadrotorPlant ──state──┐
       (road.py)                       (linear_model, reference,      (rotor_mix)          │
                                        constraints, qp)                                   │
    Lamp (beam.py) <──────────────────────────────────────────────────────────────────────┘

``config.py`` holds the scenario, ``diagram.py`` wires it with loggers, ``run.py`` simulates it
and writes ``log.npz``/``metrics.json``/figures (``metrics.py``, ``plots.py``), ``compare.py``
puts runs side by side. Nothing is imported here: import the module you need.
"""
