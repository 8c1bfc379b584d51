"""The illumination MPC: the linear model, the follow reference, the illumination constraints
and the LeafSystem that solves its QP each period."""
