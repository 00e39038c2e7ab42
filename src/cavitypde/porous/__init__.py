"""Resolved gas flow through the granular medium (FiPy solvers and their exact solutions).

* :mod:`cavitypde.porous.problem`      -- the one mesh-agnostic FiPy problem (Darcy/Forchheimer, steady and
  transient, Picard with explicit face coefficients); the FiPy import immune to sys.argv and FIPY_*;
* :mod:`cavitypde.porous.exact`        -- exact / semi-analytic steady solutions (ring: darcy, ergun-local,
  ergun-ambient; buried circle: bipolar Darcy);
* :mod:`cavitypde.porous.radial`       -- the ring on a cylindrical 1-D mesh (steady, transient);
* :mod:`cavitypde.porous.coupled`      -- the moving ring coupled to the ODE (``leak=transient``);
* :mod:`cavitypde.porous.resolved`     -- the resolved quasi-steady leak-off used inside the ODE (``leak=resolved``);
* :mod:`cavitypde.porous.meshes`       -- gmsh meshes (bed with walls and free surface, structured ring), cached;
* :mod:`cavitypde.porous.bed2d`        -- the 2-D bed solver on those meshes;
* :mod:`cavitypde.porous.leakoff2d`    -- the physics of ``cavitypde leakoff2d`` and the N1-N7 audit;
* :mod:`cavitypde.porous.report`       -- the physics of ``cavitypde leakoff``;
* :mod:`cavitypde.porous.leakmap`      -- the approximation map of eq. 3.14 and the trajectory audit;
* :mod:`cavitypde.porous.verification` -- checks for ``cavitypde verify``.

FiPy is imported lazily, inside the functions that need it (:func:`cavitypde.porous.problem.import_fipy`).
"""
