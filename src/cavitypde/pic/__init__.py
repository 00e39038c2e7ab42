"""CMP-PIC: compressible gas on a Cartesian grid coupled to Lagrangian parcels with a CG-DEM.

Particle phase and coupling (paper eq. 2.4, section 6.2; see ``docs/pic.md``):

* :mod:`cavitypde.pic.parcels` (``Parcels``, ``ParcelParams``), :mod:`cavitypde.pic.mapping`
  (one quadratic B-spline kernel), :mod:`cavitypde.pic.dem` (``DEMParams``, ``contact_forces``,
  ``DEM``), :mod:`cavitypde.pic.coupling` (``CoupledStepper``, ``solve`` -> ``PicResult``),
  :mod:`cavitypde.pic.packing` (bed templates), :mod:`cavitypde.pic.driver` (the time loop).

Public API of the gas phase (paper eqs 2.1-2.3):

* :class:`cavitypde.pic.params.GasParams` -- frozen, validated parameters (SI);
* :func:`cavitypde.pic.gas.solve` -> :class:`cavitypde.pic.gas.GasResult`;
* :class:`cavitypde.pic.gas.GasStepper` -- one step at a time, with the coupling fields
  (alpha_g, u_p, f_d, q_d, beta) the coupled stepper sets;
* kernels: :func:`cavitypde.pic.riemann.hllc_flux`, :func:`cavitypde.pic.reconstruct.muscl_faces`,
  :func:`cavitypde.pic.boundary.fill_ghosts`, :mod:`cavitypde.pic.drag`,
  :mod:`cavitypde.pic.exact_riemann`.
"""

from cavitypde.pic.gas import GasResult, GasStepper, conserved, primitive, solve
from cavitypde.pic.params import GasParams

__all__ = ["GasParams", "GasResult", "GasStepper", "conserved", "primitive", "solve"]
