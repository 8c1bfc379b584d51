"""illumination/control."""
