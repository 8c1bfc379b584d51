"""tilt/scene."""
