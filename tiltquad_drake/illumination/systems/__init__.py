"""The illumination quadrotor's physical blocks: the Euler-angle plant, its rotor mix, the
ground vehicle it follows and the lamp it carries (one LeafSystem per module)."""
