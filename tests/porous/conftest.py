"""Shared fixtures of the porous-flow tests (headless)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")

# The session cache folder of meshes and bed templates is tests/conftest.py's `_cavitypde_cache`.
