"""illumination/systems."""
