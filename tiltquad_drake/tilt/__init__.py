"""tilt."""
