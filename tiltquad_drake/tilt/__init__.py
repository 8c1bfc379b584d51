"""The tilting quadrotor with NMPC, flying through the report's room.

``params`` and ``room`` (the vehicle and the room), ``scenario`` (the ``tilt:`` section),
``systems/`` (one LeafSystem per physical block), ``control/`` (the NMPC: OCP math, back ends,
the LeafSystem), ``diagram``, ``run``, ``metrics``, ``plots``, ``compare``, ``campaign``,
``scene/`` (Meshcat) and ``contract`` (what the registry calls). See ``docs/architecture.md``.
"""
