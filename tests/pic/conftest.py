"""Shared fixtures of the particle-solver tests."""

import numpy as np
import pytest

from cavitypde.pic.parcels import Parcels


def _random_parcels(n, seed, box):
    """``n`` parcels of radius 0.02 m (+-20 %) uniformly in ``box`` [m], random velocities [m/s] and spins
    [1/s] (overlapping: a contact-rich set for the DEM kernels), from ``seed``."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (n, 2)) * box
    r = rng.uniform(0.8, 1.2, n) * 0.02
    p = Parcels.from_radii(x, r, 1.0)
    p.v[:] = rng.normal(0, 0.1, (n, 2))
    p.w[:] = rng.normal(0, 1.0, n)
    return p


@pytest.fixture
def random_parcels():
    """The factory ``random_parcels(n, seed, box) -> Parcels`` (see :func:`_random_parcels`)."""
    return _random_parcels
