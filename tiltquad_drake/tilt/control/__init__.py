"""The tilting quadrotor's NMPC in three layers: the OCP as math (``ocp``, ``model``), back
ends that only solve (``nlp_solver``, ``rti_solver`` behind the leaf ``interface``; ``factory``
picks one), and the LeafSystem ``nmpc`` that decides when to solve and what to do on failure."""
