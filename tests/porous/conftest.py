"""Shared fixtures of the porous-flow tests (headless)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")

import pytest


@pytest.fixture(scope="session", autouse=True)
def _mesh_cache(tmp_path_factory):
    """gmsh meshes of the tests are built into a session folder, never into the user's cache."""
    folder = tmp_path_factory.mktemp("cavitypde-cache")
    old = os.environ.get("CAVITYPDE_CACHE")
    os.environ["CAVITYPDE_CACHE"] = str(folder)
    yield folder
    if old is None:
        os.environ.pop("CAVITYPDE_CACHE", None)
    else:
        os.environ["CAVITYPDE_CACHE"] = old
