"""cavitypde: gas-driven cavity evolution in granular media.

Three solvers that check each other:

* :mod:`cavitypde.model`  -- the closed ODE model of the seed paper (eqs 3.4, 3.7/3.9, 3.14-3.21);
* :mod:`cavitypde.pic`    -- a numpy CMP-PIC solver (compressible gas + Lagrangian parcels);
* :mod:`cavitypde.porous` -- FiPy porous-flow solvers that resolve the Ergun gas field in the ring.

All quantities are SI and per unit depth (2-D Hele-Shaw): energies in J/m, rates in J/(m s).
"""

from cavitypde.errors import CavityInputError, SolverFailure
from cavitypde.params import Params

__version__ = "0.1.0"
__all__ = ["Params", "CavityInputError", "SolverFailure", "__version__"]
