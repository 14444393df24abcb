"""The MJCF models of the MuJoCo cross-check (package data, found with importlib.resources)."""
