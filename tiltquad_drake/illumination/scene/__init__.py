"""illumination/scene."""
