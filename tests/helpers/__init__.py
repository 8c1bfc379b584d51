"""Helpers shared by the tests (``write_loop.py`` is a script run as a subprocess)."""
