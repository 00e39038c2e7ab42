"""Resolved gas flow through the granular ring (FiPy solvers and their exact solutions).

* :mod:`cavitypde.porous.exact`    -- exact / semi-analytic steady solutions (darcy, ergun-local, ergun-ambient);
* :mod:`cavitypde.porous.radial`   -- FiPy finite-volume solver on a cylindrical 1-D ring mesh (steady, transient);
* :mod:`cavitypde.porous.resolved` -- the resolved quasi-steady leak-off used inside the ODE (``leak=resolved``);
* :mod:`cavitypde.porous.coupled`  -- the transient ring coupled to the ODE (``leak=transient``);
* :mod:`cavitypde.porous.leakmap`  -- the approximation map of eq. 3.14 and the trajectory audit.

FiPy is imported lazily, inside the functions that need it.
"""
