"""Ghost cells and boundary faces of the gas solver.

Two ghost layers per side (the MUSCL stencil).  Per side (xlo, xhi, ylo, yhi):

``wall``, ``symmetry``
    Mirror images: ghost k takes the state of interior cell k counted from the face, with the
    normal velocity negated.  The boundary face then carries no mass, no energy and no tangential
    momentum; these flux components are set to exactly zero (:func:`close_faces`) so that mass and
    energy are conserved to round-off.  For the inviscid gas both are the same slip condition.
``open``
    Far field at rest (p_far, rho_far) through the acoustic characteristics normal to the side:
    with n the outward normal and Z = rho c of the first interior cell, the outgoing combination
    p + Z u_n is taken from the interior and the incoming one p - Z u_n = p_far from the far field,

        p_b = (p + p_far)/2 + Z u_n/2,      u_b = (p - p_far)/(2 Z) + u_n/2.

    Entropy and tangential velocity come from the interior on outflow (u_b > 0), from the far field
    on inflow (rho_b = rho_far (p_b/p_far)^(1/gamma), and the far field's tangential velocity, which
    is 0: the far field is at rest).  Supersonic normal flow, |u_n| >= c, copies the interior: on
    outflow no characteristic enters; on inflow the far field at rest holds no supersonic stream to
    take the state from, so the interior is extrapolated (zero gradient).  Outgoing acoustic waves
    leave without reflection to linear order, and a gas at rest at p_far stays at rest whatever its
    density (p_b = p_far and u_b = 0 exactly).

    **Not a reservoir in steady through-flow.**  The condition fixes the incoming characteristic
    p - Z u_n = p_far, so a steady flow through the side has

        p_b = p_far + Z u_n        (u_n the outward normal velocity),

    i.e. the side acts as an acoustic impedance Z = rho c: an inflow at speed |u_n| enters at
    rho c |u_n| below p_far, an outflow leaves at rho c u_n above it.  In the ``packed-bed`` check
    (u = 0.19 m/s in the channel) the inlet sits 80 Pa below its 1.02e5 Pa far field, 4 % of the
    2000 Pa driving difference; at 1.5e5 Pa, 870 Pa.  Pressure disturbances relax to p_far only by
    the waves leaving; a steady mass flux needs a pressure difference of Z |u_n| at each open end.
    A problem that needs a prescribed pressure at a through-flow boundary must set p_far higher by
    that amount (or compare with the measured boundary pressure, as the verification does).
``periodic``
    Ghosts copied from the opposite end.

The gas volume fraction gets ghosts too (mirrored at walls and symmetry planes, copied at open
sides, periodic otherwise); the face values alpha_f = (alpha_L + alpha_R)/2 follow.

Arrays: primitive states (4, nx + 4, ny + 4) with the interior at [:, 2:-2, 2:-2].
"""

from __future__ import annotations

import numpy as np

REFLECTING = ("wall", "symmetry")


def _open_state(Wi, far, gamma, axis, outward):
    """Ghost state of an open side from the first interior cells ``Wi`` (4, m)."""
    rho_f, p_f = far
    n, t = 1 + axis, 2 - axis
    rho, un, ut, p = Wi[0], Wi[n] * outward, Wi[t], Wi[3]
    c = np.sqrt(gamma * p / rho)
    Z = rho * c
    # outgoing p + Z u_n from the interior, incoming p - Z u_n = p_far from the far field at rest
    pb = 0.5 * (p + p_f) + 0.5 * Z * un
    ub = 0.5 * (p - p_f) / Z + 0.5 * un
    out = ub > 0.0
    pb_safe = np.maximum(pb, 1e-300)
    rb = np.where(out, rho * (pb_safe / p) ** (1.0 / gamma), rho_f * (pb_safe / p_f) ** (1.0 / gamma))
    G = np.empty_like(Wi)
    G[0] = rb
    G[n] = ub * outward
    G[t] = np.where(out, ut, 0.0)
    G[3] = pb
    # supersonic flow either way (no incoming characteristic on outflow; on inflow the far field at
    # rest holds no stream to take the state from) or a non-positive boundary pressure: copy
    copy = (np.abs(un) >= c) | (pb <= 0.0)
    if np.any(copy):
        G[:, copy] = Wi[:, copy]
    return G


def fill_ghosts(Wp, bc, far, gamma, active=(True, True)):
    """Fill the two ghost layers of ``Wp`` in place.

    Parameters
    ----------
    Wp : ndarray, shape (4, nx + 4, ny + 4)
        Primitive variables with the interior already set.
    bc : tuple of 4 str
        Boundary names (xlo, xhi, ylo, yhi).
    far : tuple of 4 (rho_far, p_far) pairs
        Far-field state of each side (used by ``open`` sides) [kg/m^3], [Pa].
    gamma : float
        Adiabatic index.
    active : (bool, bool)
        Whether the x and y axes carry fluxes; ghosts of an inactive axis are not needed.
    """
    for axis in (0, 1):
        if not active[axis]:
            continue
        a = 1 + axis
        # work on the lines of the interior range of the other axis
        if axis == 0:
            V = Wp[:, :, 2:-2]
        else:
            V = Wp[:, 2:-2, :]
        Vt = np.moveaxis(V, a, 1)     # (4, n+4, m) view
        n4 = Vt.shape[1]
        for k, (side, outward) in enumerate(((2 * axis, -1.0), (2 * axis + 1, 1.0))):
            kind = bc[side]
            if outward < 0:
                g, i_near = (1, 0), (2, 3)       # ghost 1 mirrors cell 2, ghost 0 mirrors cell 3
            else:
                g, i_near = (n4 - 2, n4 - 1), (n4 - 3, n4 - 4)
            if kind == "periodic":
                if outward < 0:
                    Vt[:, 0:2] = Vt[:, n4 - 4:n4 - 2]
                else:
                    Vt[:, n4 - 2:n4] = Vt[:, 2:4]
            elif kind in REFLECTING:
                for gi, ii in zip(g, i_near):
                    Vt[:, gi] = Vt[:, ii]
                    Vt[1 + axis, gi] *= -1.0
            else:  # open
                G = _open_state(Vt[:, i_near[0]], far[side], gamma, axis, outward)
                Vt[:, g[0]] = G
                Vt[:, g[1]] = G


def pad_alpha(alpha, bc):
    """Gas volume fraction with one ghost layer per side, shape (nx + 2, ny + 2)."""
    modes = []
    for lo, hi in ((bc[0], bc[1]), (bc[2], bc[3])):
        modes.append("wrap" if lo == "periodic" else None)
    ap = np.pad(alpha, 1, mode="edge")           # open: copy; reflecting: mirror (same for 1 layer)
    if modes[0] == "wrap":
        ap[0, 1:-1], ap[-1, 1:-1] = alpha[-1], alpha[0]
    if modes[1] == "wrap":
        ap[1:-1, 0], ap[1:-1, -1] = alpha[:, -1], alpha[:, 0]
    return ap


def face_alpha(alpha, bc):
    """Face values of the gas volume fraction, the mean of the two adjacent cells.

    Returns
    -------
    afx : ndarray, shape (nx + 1, ny)
        On the faces normal to x.
    afy : ndarray, shape (nx, ny + 1)
        On the faces normal to y.
    """
    ap = pad_alpha(np.asarray(alpha, dtype=float), bc)
    afx = 0.5 * (ap[:-1, 1:-1] + ap[1:, 1:-1])
    afy = 0.5 * (ap[1:-1, :-1] + ap[1:-1, 1:])
    return afx, afy


def close_faces(Fx, Fy, bc):
    """Zero the mass, energy and tangential-momentum fluxes of wall and symmetry faces (in place).

    ``Fx`` (4, nx + 1, ny) and ``Fy`` (4, nx, ny + 1) are the face fluxes (any weighting).
    """
    if bc[0] in REFLECTING:
        Fx[[0, 2, 3], 0, :] = 0.0
    if bc[1] in REFLECTING:
        Fx[[0, 2, 3], -1, :] = 0.0
    if bc[2] in REFLECTING:
        Fy[[0, 1, 3], :, 0] = 0.0
    if bc[3] in REFLECTING:
        Fy[[0, 1, 3], :, -1] = 0.0
