r"""The equivalent-circle model of a buried cavity (paper section 4.2, eq. 4.3).

The effective radius ``R_eff`` of the buried cavity is predicted by the *symmetric* three-equation
model (3.4, 3.7 or 3.9, 3.14) of a circular cavity in a ring of initial outer radius::

    R_m0 = delta D_b,        delta = sqrt(A_s,app/(pi D_b^2)) = R_m,eff^0/D_b        (4.3)

with the shape factor ``delta = Params.delta`` (2.0 by default, the paper's value).  Everything else
(leak-off law, thermodynamics, R0, injection) is that of the symmetric model.  The dimensionless
numbers and ``R* = R/L`` are reported with ``L = D_b`` (Tables 2 and 3 do so): the modified
parameters carry ``geometry = 'buried'``, for which :attr:`cavitypde.params.Params.L` is D_b.
"""

from __future__ import annotations

from cavitypde.errors import CavityInputError
from cavitypde.model import symmetric
from cavitypde.model.result import CavityResult
from cavitypde.params import Params


def equivalent_params(p: Params) -> Params:
    """``p`` with ``R_m0 = delta D_b`` (D_b kept, so Pi numbers and R* still use L = D_b)."""
    if p.D_b is None:
        raise CavityInputError("D_b is unset: the equivalent-circle model needs a buried case (D_b > R0 [m])")
    R_m0 = p.delta * p.D_b
    if R_m0 <= p.R0:
        raise CavityInputError(f"delta * D_b = {R_m0:g} m is out of range: accepted > R0 = {p.R0:g} m (raise delta)")
    return p.replace(R_m0=R_m0, geometry="buried")


def solve(p: Params, *, formulation: str = "dimensional", leak_velocity=None, progress=None) -> CavityResult:
    """Integrate the equivalent-circle model: :func:`cavitypde.model.symmetric.solve` on
    :func:`equivalent_params` ``(p)``, with ``model = 'equivalent'`` (``leak_velocity``, ``progress``
    as there).

    ``result.params`` is the modified parameter set (``R_m0 = delta D_b``, ``D_b`` unchanged,
    ``geometry = 'buried'`` so that L = D_b).
    """
    return symmetric.solve(equivalent_params(p), formulation=formulation, model="equivalent",
                           leak_velocity=leak_velocity, progress=progress)
