"""CMP-PIC: compressible gas on a Cartesian grid (this package) coupled to Lagrangian parcels (next issue).

Public API of the gas phase (paper eqs 2.1-2.3):

* :class:`cavitypde.pic.params.GasParams` -- frozen, validated parameters (SI);
* :func:`cavitypde.pic.gas.solve` -> :class:`cavitypde.pic.gas.GasResult`;
* :class:`cavitypde.pic.gas.GasStepper` -- one step at a time, with the coupling fields
  (alpha_g, u_p, f_d, q_d, beta) the parcel solver will set;
* kernels: :func:`cavitypde.pic.riemann.hllc_flux`, :func:`cavitypde.pic.reconstruct.muscl_faces`,
  :func:`cavitypde.pic.boundary.fill_ghosts`, :mod:`cavitypde.pic.drag`,
  :mod:`cavitypde.pic.exact_riemann`.
"""

from cavitypde.pic.gas import GasResult, GasStepper, conserved, primitive, solve
from cavitypde.pic.params import GasParams

__all__ = ["GasParams", "GasResult", "GasStepper", "conserved", "primitive", "solve"]
