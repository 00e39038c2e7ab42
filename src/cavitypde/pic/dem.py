r"""Coarse-grained DEM of the parcels: linear spring-dashpot contacts with Coulomb friction.

Contact law (Cundall & Strack 1979, in the linear form of e.g. Luding 2008, "Cohesive, frictional
powders: contact models for tension", and of the MFiX DEM documentation), for two disks i, j in
contact (overlap delta = r_i + r_j - |x_j - x_i| > 0, unit normal n from i to j, tangent
t = (-n_y, n_x)):

* normal force on j: F_n = (k_n delta - eta_n v_n) n, v_n = (v_j - v_i) . n (tension allowed while
  delta > 0, so that the restitution coefficient is the one of the damped oscillator, below);
* tangential spring: the tangential displacement xi (stored per contact, reset when the contact
  opens) grows with the relative velocity of the contact points,
  v_t = (v_j - v_i) . t - (omega_i r_i + omega_j r_j); the trial force is F_t = -k_t xi - eta_t v_t,
  capped by Coulomb, |F_t| <= mu max(F_n, 0); when capped (sliding) the spring is reset to
  xi = -(F_t + eta_t v_t)/k_t (Cundall's rescaling);
* torques: -r_i F_t on i and -r_j F_t on j (the contact force acts at the surface);
* parcel-wall: the same law with the wall a body at rest of infinite mass (n the inward normal).

Rolling: each parcel carries an angular velocity omega [rad/s] with the moment of inertia of a disk,
I = M r^2/2, so a disk rolls without slipping when friction allows it.  No rolling resistance.

Constants and their sources
---------------------------
* Damping from restitution: the linear oscillator m* x'' + eta x' + k x = 0 released at x = 0 with
  speed v leaves at x = 0 with speed e v, e = exp(-pi zeta/sqrt(1 - zeta^2)), zeta = eta/(2 sqrt(k m*)),
  so zeta = -ln e/sqrt(pi^2 + ln^2 e) (:func:`damping_from_restitution`); contact duration
  t_c = pi/sqrt(k/m* - (eta/2m*)^2) (:func:`contact_time`).
* Stiffness from a maximum overlap: an undamped head-on impact at the characteristic speed v_c stops
  at delta_max = v_c sqrt(m*/k), so k_n = m* v_c^2/delta_max^2 (:func:`stiffness_from_overlap`;
  default delta_max = 1 % of the radius, the usual CG-DEM choice, e.g. Sakai & Koshizuka 2009).
* k_t = k_n/3: for a disk (I = M r^2/2) the contact point moves tangentially with the effective mass
  m*/3, so k_t = k_n/3 gives the tangential oscillation the period of the normal one (the 2-D
  counterpart of the k_t = 2/7 k_n of spheres); eta_t = eta_n sqrt(k_t/(3 k_n)) (= eta_n/3) gives it
  the same damping ratio.  Then a contact that sticks throughout reverses its contact-point
  tangential velocity with the normal restitution e, and it sticks iff |v_t| <= 3 mu |v_n| (tested).
* DEM sub-step dt = t_c/``steps_per_contact`` (default 20) with the smallest pair mass m* = M_min/2
  (or M_min against a wall); velocity Verlet with the dashpot at the predicted velocity and a
  second-order treatment of contacts that open or close inside a sub-step (:meth:`DEM.substep`).
  Measured worst restitution error over the contact phase: 5.0 % (e = 0.1), 1.0 % (0.5), 0.12 %
  (0.9) at t_c/20, second order; use >= 50 sub-steps per contact for 1 % at e <= 0.5.

Contact search: :class:`NeighbourList`, scipy's ``cKDTree.query_pairs`` with a Verlet skin (cut-off
2 r_max + skin), rebuilt only when a parcel has moved more than half the skin since the last build;
periodic axes via the tree's ``boxsize`` and the minimum-image convention.

Energy account (SI, whole cell width as the masses): :attr:`DEM.dissipated` [J] accumulates the work
that the normal and tangential dashpots and Coulomb sliding take from the parcels, exactly as the
Verlet step integrates them (see :meth:`DEM.substep`), and :meth:`DEM.elastic_energy` [J] is the
energy in the springs of the current contacts, k_n delta^2/2 + k_t xi^2/2 (parcel-parcel and walls).
KE + elastic + dissipated is then constant up to the integration error of the springs: second order
in the sub-step for normal contacts, measured 0.9 % of the kinetic energy of a head-on collision at
t_c/20 for e = 0.1 (``tests/pic/test_dem_energy.py``); frictionless elastic contacts dissipate
exactly nothing.

Compiled path: with numba installed (and ``CAVITYPDE_NO_NUMBA`` unset), :meth:`DEM.substep` runs two
fused kernels of :mod:`cavitypde.pic._compiled` (prediction; contact forces of pairs and walls,
velocity update, opening/closing, energy) and the neighbour list comes from a compiled cell list;
the numpy formulation here is their oracle (same results to 1e-12, ``tests/pic/test_pic_kernels.py``,
same pairs in the same order, ``tests/pic/test_dem.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cavitypde.checks import in_range, is_int, positive, python_numbers, require

import numpy as np


__all__ = ["DEMParams", "damping_from_restitution", "restitution_from_damping", "contact_time",
           "stiffness_from_overlap", "contact_forces", "wall_forces", "NeighbourList", "DEM"]


# ------------------------------------------------------------------------- helpers (tested)
def damping_ratio(e):
    """Damping ratio zeta of the linear spring-dashpot that gives restitution ``e`` in (0, 1]."""
    e = float(e)
    require(0.0 < e <= 1.0, "restitution", "0 < e <= 1", e)
    le = math.log(e)
    return -le / math.sqrt(math.pi**2 + le * le)


def damping_from_restitution(kn, m_eff, e):
    """Dashpot coefficient eta [kg/s] giving restitution ``e`` for stiffness ``kn`` [N/m] and pair mass
    ``m_eff`` [kg] (arrays broadcast): eta = 2 zeta sqrt(kn m_eff)."""
    return 2.0 * damping_ratio(e) * np.sqrt(np.asarray(kn, float) * np.asarray(m_eff, float))


def restitution_from_damping(kn, m_eff, eta):
    """Inverse of :func:`damping_from_restitution`: e = exp(-pi zeta/sqrt(1 - zeta^2))."""
    z = np.asarray(eta, float) / (2.0 * np.sqrt(np.asarray(kn, float) * np.asarray(m_eff, float)))
    return np.exp(-np.pi * z / np.sqrt(1.0 - z * z))


def contact_time(kn, m_eff, eta):
    """Duration [s] of a linear spring-dashpot contact: pi/sqrt(kn/m* - (eta/2m*)^2)."""
    m = np.asarray(m_eff, float)
    return np.pi / np.sqrt(np.asarray(kn, float) / m - (np.asarray(eta, float) / (2.0 * m)) ** 2)


def stiffness_from_overlap(m_eff, v_char, delta_max):
    """Normal stiffness [N/m] that stops a head-on impact at speed ``v_char`` [m/s] within the overlap
    ``delta_max`` [m] (undamped energy balance): kn = m* v_c^2/delta_max^2."""
    return float(m_eff) * float(v_char) ** 2 / float(delta_max) ** 2


@dataclass(frozen=True, kw_only=True)
class DEMParams:
    """Contact law and DEM numerics (SI), frozen and validated.

    Attributes
    ----------
    kn : float
        Normal stiffness of a contact [N/m] (parcel-parcel and parcel-wall); build it with
        :func:`stiffness_from_overlap` (see :meth:`for_parcels`).
    restitution : float
        Normal restitution coefficient e in (0, 1] (parcel-parcel and parcel-wall).
    mu : float
        Coulomb friction coefficient >= 0 (parcel-parcel and parcel-wall).
    kt_ratio : float
        k_t/k_n (default 1/3, period of the tangential oscillation of a disk = the normal one).
    steps_per_contact : int
        Sub-steps per contact duration (dt_DEM = t_c/steps_per_contact), >= 8.
    skin : float
        Verlet skin of the neighbour list [m] (> 0).
    """

    kn: float
    restitution: float = 0.9
    mu: float = 0.3
    kt_ratio: float = 1.0 / 3.0
    steps_per_contact: int = 20
    skin: float = 1e-3

    def __post_init__(self):
        positive("kn", self.kn, "a stiffness > 0 [N/m]")
        in_range("restitution", self.restitution, 0.0, 1.0, lo_open=True, accepted="0 < e <= 1")
        in_range("mu", self.mu, 0.0, 1e3, accepted="0 <= mu <= 1e3")
        in_range("kt_ratio", self.kt_ratio, 0.0, 1e3, accepted="0 <= kt_ratio <= 1e3")
        require(is_int(self.steps_per_contact) and 8 <= self.steps_per_contact <= 100_000,
                "steps_per_contact", "an integer in [8, 100000]", self.steps_per_contact)
        positive("skin", self.skin, "a length > 0 [m]")
        python_numbers(self)  # NumPy scalars as Python numbers (the set-up's JSON)

    @classmethod
    def for_parcels(cls, M_min, r_min, v_char, overlap=0.01, **kw):
        """Stiffness from the maximum-overlap criterion: a head-on impact of the lightest pair
        (m* = M_min/2) at ``v_char`` [m/s] overlaps at most ``overlap`` r_min; skin 0.2 r_min."""
        kn = stiffness_from_overlap(0.5 * M_min, v_char, overlap * r_min)
        kw.setdefault("skin", 0.2 * r_min)
        return cls(kn=kn, **kw)

    @property
    def zeta(self) -> float:
        """Damping ratio of the normal (and tangential) dashpot."""
        return damping_ratio(self.restitution)

    @property
    def kt(self) -> float:
        """Tangential stiffness [N/m]."""
        return self.kt_ratio * self.kn

    def dt(self, m_eff_min):
        """DEM sub-step [s] for the lightest pair mass ``m_eff_min`` [kg]."""
        eta = damping_from_restitution(self.kn, m_eff_min, self.restitution)
        return float(contact_time(self.kn, m_eff_min, eta)) / self.steps_per_contact


# ------------------------------------------------------------------------- kernels
def _pair_law(delta, vn, vt, kn, eta, mu, kt, eta_t, xi, dxi):
    """Normal and tangential force magnitudes (on body j) and the new tangential displacement
    (``dxi`` its increment over the step)."""
    Fn = kn * delta - eta * vn
    if xi is None:
        return Fn, np.zeros_like(Fn), None
    xi_new = xi + dxi
    Ft = -kt * xi_new - eta_t * vt
    cap = mu * np.maximum(Fn, 0.0)
    slide = np.abs(Ft) > cap
    if np.any(slide):
        Ft = np.where(slide, np.sign(Ft) * cap, Ft)
        if kt > 0:
            xi_new = np.where(slide, -(Ft + eta_t * vt) / kt, xi_new)
        else:
            xi_new = np.where(slide, 0.0, xi_new)
    return Fn, Ft, xi_new


def min_image(d, box):
    """Apply the minimum-image convention in place to separations ``d`` (P, 2) on periodic axes
    (``box`` = (Lx or 0, Ly or 0) [m], 0 for a non-periodic axis)."""
    if box is None:
        return d
    for a in (0, 1):
        L = box[a]
        if L:
            d[:, a] -= L * np.round(d[:, a] / L)
    return d


def contact_forces(x, v, w, r, pairs, kn, eta, mu, *, kt=0.0, eta_t=0.0, xi=None, dt=0.0, box=None,
                   disp=None, energy=None):
    """Forces and torques of the parcel-parcel contacts (pure; arrays in SI).

    Parameters
    ----------
    x, v : ndarray (N, 2)
        Positions [m] and velocities [m/s].
    w : ndarray (N,)
        Angular velocities [rad/s] (counter-clockwise).
    r : ndarray (N,)
        Collision radii [m].
    pairs : ndarray (P, 2) of int
        Candidate pairs (i, j) (e.g. from :class:`NeighbourList`); pairs not in contact give zero.
    kn : float
        Normal stiffness [N/m].
    eta : float or ndarray (P,)
        Normal dashpot coefficient [kg/s] (per pair: :func:`damping_from_restitution` of its m*).
    mu : float
        Friction coefficient [-].
    kt, eta_t : float, float or ndarray (P,)
        Tangential stiffness [N/m] and dashpot [kg/s].
    xi : ndarray (P,), optional
        Tangential spring displacement of each pair [m] at the start of the step; None: no
        tangential force (frictionless normal contacts only).
    dt : float
        Step [s] over which ``xi`` grows with the tangential velocity.
    box : (float, float), optional
        Periodic lengths (0 for a non-periodic axis) for the minimum image.
    disp : (ndarray (N, 2), ndarray (N,)), optional
        Displacements [m] and rotations [rad] of the parcels over the step; when given, ``xi`` grows
        by the relative tangential displacement of the contact points (second order in a
        velocity-Verlet step) instead of v_t dt.
    energy : dict, optional
        When given, filled with the parts the energy account of :class:`DEM` needs: ``"D"`` (N, 2)
        [N] and ``"TD"`` (N,) [N m], the dissipative part of ``F`` and ``T`` (the normal dashpot
        -eta v_n and the tangential force less its spring, F_t + k_t xi_new), and ``"plastic"`` [J],
        the tangential spring energy destroyed in the step by Coulomb sliding and by contacts that
        opened (see :meth:`DEM.substep`).

    Returns
    -------
    F : ndarray (N, 2)
        Contact force on each parcel [N].
    T : ndarray (N,)
        Contact torque on each parcel [N m].
    xi_new : ndarray (P,) or None
        Tangential displacement after the step (0 for pairs not in contact).
    """
    N = len(x)
    F = np.zeros((N, 2))
    T = np.zeros(N)
    if energy is not None:
        energy.update(D=np.zeros((N, 2)), TD=np.zeros(N), plastic=0.0)
    if len(pairs) == 0:
        return F, T, (None if xi is None else np.zeros(0))
    i, j = pairs[:, 0], pairs[:, 1]
    d = min_image(x[j] - x[i], box)
    dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    delta = r[i] + r[j] - dist
    on = delta > 0.0
    xi_out = None if xi is None else np.zeros(len(pairs))
    if energy is not None and xi is not None:
        off = np.nonzero(~on & (xi != 0.0))[0]
        if len(off):
            io, jo = i[off], j[off]
            no = d[off] / dist[off, None]
            to = np.column_stack([-no[:, 1], no[:, 0]])
            if disp is not None:
                dd = disp[0][jo] - disp[0][io]
                dxo = np.einsum("ij,ij->i", dd, to) - (disp[1][io] * r[io] + disp[1][jo] * r[jo])
            else:
                dvo = v[jo] - v[io]
                dxo = (np.einsum("ij,ij->i", dvo, to) - (w[io] * r[io] + w[jo] * r[jo])) * dt
            energy["plastic"] = _opened_energy(kt, xi[off], dxo)
    if not np.any(on):
        return F, T, xi_out
    i, j, d, dist, delta = i[on], j[on], d[on], dist[on], delta[on]
    eta_on = eta[on] if np.ndim(eta) else eta
    eta_t_on = eta_t[on] if np.ndim(eta_t) else eta_t
    n = d / dist[:, None]
    t = np.column_stack([-n[:, 1], n[:, 0]])
    dv = v[j] - v[i]
    vn = np.einsum("ij,ij->i", dv, n)
    vt = np.einsum("ij,ij->i", dv, t) - (w[i] * r[i] + w[j] * r[j])
    if disp is not None and xi is not None:
        ddx, dth = disp
        dd = ddx[j] - ddx[i]
        dxi = np.einsum("ij,ij->i", dd, t) - (dth[i] * r[i] + dth[j] * r[j])
    else:
        dxi = vt * dt
    Fn, Ft, xin = _pair_law(delta, vn, vt, kn, eta_on, mu, kt, eta_t_on,
                            None if xi is None else xi[on], dxi)
    f = Fn[:, None] * n + Ft[:, None] * t
    for k in (0, 1):
        F[:, k] += np.bincount(j, f[:, k], N) - np.bincount(i, f[:, k], N)
    T -= np.bincount(i, r[i] * Ft, N) + np.bincount(j, r[j] * Ft, N)
    if xi is not None:
        xi_out[on] = xin
    if energy is not None:
        Fd = -eta_on * vn
        Ftd = Ft if xi is None else Ft + kt * xin
        f = Fd[:, None] * n + Ftd[:, None] * t
        D = energy["D"]
        for k in (0, 1):
            D[:, k] += np.bincount(j, f[:, k], N) - np.bincount(i, f[:, k], N)
        energy["TD"] -= np.bincount(i, r[i] * Ftd, N) + np.bincount(j, r[j] * Ftd, N)
        if xi is not None:
            energy["plastic"] += _slide_energy(kt, xi[on], dxi, xin)
    return F, T, xi_out


def _opened_energy(kt, xi0, dxi):
    """Tangential spring energy [J] that the reset of the contacts that opened in the step removes:
    the stored k_t xi0^2/2 less the work of the spring force -k_t xi0 (applied over the first half
    of the step) on the displacement dxi, i.e. :func:`_slide_energy` with xi1 = 0."""
    return float(np.sum(kt * 0.5 * xi0 * (xi0 + dxi)))


def _slide_energy(kt, xi0, dxi, xi1):
    """Spring energy [J] that Cundall's rescaling removes: k_t (xi0 + xi1)/2 (xi0 + dxi - xi1), the
    force at the mid-point of the step times the slip (zero for a contact that sticks)."""
    return float(np.sum(kt * 0.5 * (xi0 + xi1) * (xi0 + dxi - xi1)))


def wall_forces(x, v, w, r, walls, kn, eta, mu, *, kt=0.0, eta_t=0.0, xi=None, dt=0.0, disp=None,
                energy=None):
    """Forces and torques of plane walls on the parcels.

    ``walls`` is a list of (axis, position [m], inward sign +1/-1): the wall x_axis = position with
    the domain on the side ``sign``.  ``eta``, ``eta_t`` per parcel (N,) or scalars (the wall has
    infinite mass, m* = M).  ``xi`` (N, len(walls)) the tangential displacement per parcel and wall;
    ``disp`` and ``energy`` as in :func:`contact_forces`.  Returns (F (N, 2), T (N,), xi_new).
    """
    N = len(x)
    F = np.zeros((N, 2))
    T = np.zeros(N)
    xi_out = None if xi is None else np.zeros_like(xi)
    if energy is not None:
        energy.update(D=np.zeros((N, 2)), TD=np.zeros(N), plastic=0.0)
    for k, (axis, pos, sign) in enumerate(walls):
        gap = sign * (x[:, axis] - pos)
        delta = r - gap
        if energy is not None and xi is not None:
            off = np.nonzero(~(delta > 0.0) & (xi[:, k] != 0.0))[0]
            if len(off):
                no = np.zeros((len(off), 2))
                no[:, axis] = sign
                to = np.column_stack([-no[:, 1], no[:, 0]])
                if disp is not None:
                    dxo = np.einsum("ij,ij->i", disp[0][off], to) - disp[1][off] * r[off]
                else:
                    dxo = (np.einsum("ij,ij->i", v[off], to) - w[off] * r[off]) * dt
                energy["plastic"] += _opened_energy(kt, xi[off, k], dxo)
        on = np.nonzero(delta > 0.0)[0]
        if len(on) == 0:
            continue
        n = np.zeros((len(on), 2))
        n[:, axis] = sign
        t = np.column_stack([-n[:, 1], n[:, 0]])
        vv = v[on]
        vn = np.einsum("ij,ij->i", vv, n)
        vt = np.einsum("ij,ij->i", vv, t) - w[on] * r[on]
        e_on = eta[on] if np.ndim(eta) else eta
        et_on = eta_t[on] if np.ndim(eta_t) else eta_t
        if disp is not None and xi is not None:
            dxi = np.einsum("ij,ij->i", disp[0][on], t) - disp[1][on] * r[on]
        else:
            dxi = vt * dt
        Fn, Ft, xin = _pair_law(delta[on], vn, vt, kn, e_on, mu, kt, et_on,
                                None if xi is None else xi[on, k], dxi)
        F[on] += Fn[:, None] * n + Ft[:, None] * t
        T[on] -= r[on] * Ft
        if xi is not None:
            xi_out[on, k] = xin
        if energy is not None:
            Ftd = Ft if xi is None else Ft + kt * xin
            energy["D"][on] += (-e_on * vn)[:, None] * n + Ftd[:, None] * t
            energy["TD"][on] -= r[on] * Ftd
            if xi is not None:
                energy["plastic"] += _slide_energy(kt, xi[on, k], dxi, xin)
    return F, T, xi_out


# ------------------------------------------------------------------------- contact search
class NeighbourList:
    """Verlet list of candidate pairs from ``scipy.spatial.cKDTree`` (or, when the compiled kernels
    are in use, the same pairs in the same order from the cell list of
    :func:`cavitypde.pic._compiled.cell_pairs`).

    Pairs closer than 2 r_max + skin are kept; :meth:`update` rebuilds only when some parcel has
    moved more than skin/2 since the last build (then no pair can have come into contact unseen).
    ``n_builds`` counts the rebuilds.
    """

    def __init__(self, skin, box=None, origin=(0.0, 0.0)):
        self.skin = float(skin)
        self.box = box
        self.origin = np.asarray(origin, float)
        self.pairs = np.zeros((0, 2), dtype=np.intp)
        self.x_ref = None
        self.n_builds = 0

    def needs_rebuild(self, x):
        if self.x_ref is None or len(self.x_ref) != len(x):
            return True
        d = min_image(x - self.x_ref, self.box)
        return float(np.max(np.einsum("ij,ij->i", d, d), initial=0.0)) > (0.5 * self.skin) ** 2

    def build(self, x, r):
        from scipy.spatial import cKDTree

        from cavitypde.pic import _compiled

        cut = 2.0 * float(np.max(r, initial=0.0)) + self.skin
        cells = None
        if len(x) >= 2 and _compiled.use_compiled():
            cells = _compiled.cell_pairs(x, cut, self.box, self.origin)
        if cells is not None:
            self.pairs = cells                 # same pairs, same order (compiled cell list)
        elif len(x) < 2:
            self.pairs = np.zeros((0, 2), dtype=np.intp)
        else:
            if self.box is not None and any(self.box):
                L = np.array([b if b else np.inf for b in self.box])
                pts = x - self.origin
                for a in (0, 1):
                    if self.box[a]:
                        pts[:, a] = np.mod(pts[:, a], self.box[a])
                        pts[:, a] = np.where(pts[:, a] >= self.box[a], 0.0, pts[:, a])
                # cKDTree wants a finite box on every axis: pad a non-periodic one
                span = np.ptp(pts, axis=0) + 4 * cut + 1.0
                Lb = np.where(np.isfinite(L), L, span)
                pts = np.where(np.isfinite(L), pts, pts - pts.min(axis=0) + 2 * cut)
                tree = cKDTree(pts, boxsize=Lb)
            else:
                tree = cKDTree(x)
            self.pairs = tree.query_pairs(cut, output_type="ndarray").astype(np.intp)
            if len(self.pairs):
                self.pairs.sort(axis=1)
                order = np.lexsort((self.pairs[:, 1], self.pairs[:, 0]))
                self.pairs = self.pairs[order]
        self.x_ref = x.copy()
        self.n_builds += 1
        return self.pairs

    def update(self, x, r):
        """The pair list for positions ``x``; True as second value if it was rebuilt."""
        if self.needs_rebuild(x):
            return self.build(x, r), True
        return self.pairs, False


def carry_history(old_pairs, old_xi, new_pairs, n):
    """Tangential displacements of ``new_pairs`` taken from ``old_pairs`` (0 for new pairs)."""
    new_xi = np.zeros(len(new_pairs))
    if len(old_pairs) == 0 or len(new_pairs) == 0 or old_xi is None:
        return new_xi
    from cavitypde.pic import _compiled

    kern = getattr(_compiled, "compiled_carry_kernel", None)
    if _compiled.use_compiled() and kern is not None and kern(
            np.ascontiguousarray(old_pairs, np.intp), np.ascontiguousarray(old_xi, float),
            np.ascontiguousarray(new_pairs, np.intp), new_xi):
        return new_xi                 # sorted lists (as NeighbourList builds them): one merge
    ko = old_pairs[:, 0].astype(np.int64) * n + old_pairs[:, 1]
    kn_ = new_pairs[:, 0].astype(np.int64) * n + new_pairs[:, 1]
    order = np.argsort(ko)
    ko_s = ko[order]
    pos = np.searchsorted(ko_s, kn_)
    pos = np.minimum(pos, len(ko_s) - 1)
    hit = ko_s[pos] == kn_
    new_xi[hit] = old_xi[order[pos[hit]]]
    return new_xi


def _task_split(pairs, n, threads):
    """The parcel that splits the compiled correction's two tasks (:func:`cavitypde.pic._compiled.
    correct_kernel`): the i of the middle pair (about half the pairs each) on two or more threads,
    ``n`` (all in the first task) on one.  For a pair list sorted by i with i < j any split gives
    the same bits."""
    return int(pairs[len(pairs) // 2, 0]) if len(pairs) and threads > 1 else n


# ------------------------------------------------------------------------- the DEM integrator
class DEM:
    """Contacts, histories and the velocity-Verlet sub-step of a set of parcels.

    Parameters
    ----------
    params : DEMParams
    parcels : cavitypde.pic.parcels.Parcels
        Advanced in place.
    walls : list of (axis, position, sign)
        Plane walls (see :func:`wall_forces`).
    box : (float, float), optional
        Periodic lengths (0 for a non-periodic axis); positions are wrapped into
        [origin, origin + L) on periodic axes.
    origin : (float, float)
        Lower-left corner of the domain [m].
    """

    def __init__(self, params, parcels, walls=(), box=None, origin=(0.0, 0.0)):
        self.params = params
        self.p = parcels
        self.walls = list(walls)
        self.box = box if box is not None and any(box) else None
        self.origin = np.asarray(origin, float)
        self.nlist = NeighbourList(params.skin, self.box, origin)
        self.xi = np.zeros(0)
        self.xi_wall = np.zeros((parcels.n, len(self.walls)))
        self._eta = None
        self._eta_w = None
        self._fresh = False
        self.n_substeps = 0
        self.F = np.zeros((parcels.n, 2))
        self.T = np.zeros(parcels.n)
        self.D = np.zeros((parcels.n, 2))
        self.TD = np.zeros(parcels.n)
        #: energy [J] (whole width) taken from the parcels by the contacts since construction: the
        #: work of the normal and tangential dashpots and of Coulomb sliding (see :meth:`substep`)
        self.dissipated = 0.0
        self._cache = {}          # per-pair arrays of the compiled path, rebuilt with the pair list
        self._dt_cache = None     # (masses, params, dt_max())

    def dt_max(self):
        """The DEM sub-step [s] from the lightest parcel (pair mass M_min/2)."""
        if self.p.n == 0:
            return math.inf
        M = self.p.M
        c = getattr(self, "_dt_cache", None)              # (absent in DEMs pickled before it)
        if c is None or c[0] is not M or c[1] is not self.params:   # masses never change in place
            c = self._dt_cache = (M, self.params, self.params.dt(0.5 * float(np.min(M))))
        return c[2]

    def contact_free(self, span):
        """True if no contact can form while every parcel moves less than ``span`` [m]: the
        neighbour list is empty and no parcel comes within ``span`` of a wall."""
        p = self.p
        pairs = self._update_pairs()
        if len(pairs) or not (span < 0.5 * self.nlist.skin):
            return False
        for axis, pos, sign in self.walls:
            if np.any(sign * (p.x[:, axis] - pos) - p.r <= span):
                return False
        return True

    def _update_pairs(self):
        """The neighbour list at the current positions, rebuilt if needed, with the tangential
        histories and pair damping carried to the new pairs."""
        p = self.p
        old_pairs = self.nlist.pairs
        pairs, rebuilt = self.nlist.update(p.x, p.r)
        if rebuilt:
            self.xi = carry_history(old_pairs, self.xi, pairs, p.n)
            self._eta = self._pair_damping(pairs) if len(pairs) else np.zeros(0)
        return pairs

    def _pair_damping(self, pairs):
        """The dashpot coefficient [kg/s] of each pair (its pair mass M_i M_j/(M_i + M_j))."""
        from cavitypde.pic import _compiled

        M = self.p.M
        kern = getattr(_compiled, "compiled_pair_damping_kernel", None)
        if _compiled.use_compiled() and kern is not None and len(pairs):   # (the same operations)
            eta = np.empty(len(pairs))
            kern(
                np.ascontiguousarray(M, float), np.ascontiguousarray(pairs, np.intp), float(self.params.kn),
                2.0 * damping_ratio(self.params.restitution), eta)
            return eta
        m_eff = M[pairs[:, 0]] * M[pairs[:, 1]] / (M[pairs[:, 0]] + M[pairs[:, 1]])
        eta = damping_from_restitution(self.params.kn, m_eff, self.params.restitution)
        return eta

    def __getstate__(self):
        """Pickled without the compiled path's per-pair and scratch arrays (derived data, rebuilt at
        the next sub-step: a checkpoint does not carry them)."""
        d = self.__dict__.copy()
        d["_cache"] = {}
        return d

    def remove(self, keep):
        """Drop parcels where ``keep`` is False (wall histories follow; the pair list is rebuilt
        and the parcel-parcel tangential springs restart from zero).

        Energy: the springs of pairs with a dropped parcel leave with it; the reset of the springs
        of pairs of kept parcels destroys their energy, which is added to :attr:`dissipated`."""
        keep = np.asarray(keep, bool)
        pairs = self.nlist.pairs
        if len(pairs) and len(self.xi) == len(pairs):
            both = keep[pairs[:, 0]] & keep[pairs[:, 1]]
            self.dissipated += 0.5 * self.params.kt * float(np.dot(self.xi[both], self.xi[both]))
        self.xi_wall = self.xi_wall[keep]
        self.F, self.T = self.F[keep], self.T[keep]
        self.D, self.TD = self.D[keep], self.TD[keep]
        self.nlist.x_ref = None
        self.xi = np.zeros(0)
        self.nlist.pairs = np.zeros((0, 2), dtype=np.intp)
        self._fresh = False

    def forces(self, dt=0.0, disp=None, v=None, w=None):
        """Contact forces [N] and torques [N m] at the current positions (velocities ``v``, ``w``,
        default the parcels'), the tangential histories advanced by ``disp`` (or v_t dt)."""
        p, prm = self.p, self.params
        v = p.v if v is None else v
        w = p.w if w is None else w
        pairs = self._update_pairs()
        eta = self._eta
        sq = math.sqrt(prm.kt_ratio / 3.0)     # eta_t/eta_n for the damping ratio of the normal dashpot
        from cavitypde.pic import _compiled

        kern = _compiled.contact_forces_loop if _compiled.use_compiled() and len(pairs) else contact_forces
        en = {}
        F, T, self.xi = kern(p.x, v, w, p.r, pairs, prm.kn, eta, prm.mu, kt=prm.kt,
                             eta_t=eta * sq, xi=self.xi, dt=dt, box=self.box, disp=disp, energy=en)
        self.D, self.TD = en["D"], en["TD"]
        self.dissipated += en["plastic"]
        if self.walls:
            if self._eta_w is None or len(self._eta_w) != p.n:
                self._eta_w = damping_from_restitution(prm.kn, p.M, prm.restitution)
            eta_w = self._eta_w
            Fw, Tw, self.xi_wall = wall_forces(p.x, v, w, p.r, self.walls, prm.kn, eta_w, prm.mu,
                                               kt=prm.kt, eta_t=eta_w * sq, xi=self.xi_wall, dt=dt,
                                               disp=disp, energy=en)
            F += Fw
            T += Tw
            self.D += en["D"]
            self.TD += en["TD"]
            self.dissipated += en["plastic"]
        return F, T

    def elastic_energy(self):
        """Energy [J] (whole width) stored in the springs of the current contacts: sum over the
        parcel-parcel and parcel-wall contacts (overlap delta > 0 at the current positions) of
        k_n delta^2/2 + k_t xi^2/2, xi the tangential spring of the last force evaluation."""
        p, prm = self.p, self.params
        E = 0.0
        pairs, xi = self.nlist.pairs, self.xi
        if p.n and self.nlist.needs_rebuild(p.x):
            # stale list (parcels moved, or before the first step): a fresh one, the state untouched
            fresh = NeighbourList(self.nlist.skin, self.box, self.origin).build(p.x, p.r)
            xi = carry_history(pairs, xi if len(xi) == len(pairs) else None, fresh, p.n)
            pairs = fresh
        if len(pairs) and p.n:
            i, j = pairs[:, 0], pairs[:, 1]
            d = min_image(p.x[j] - p.x[i], self.box)
            delta = p.r[i] + p.r[j] - np.sqrt(np.einsum("ij,ij->i", d, d))
            on = delta > 0.0
            E += 0.5 * prm.kn * float(np.dot(delta[on], delta[on]))
            if len(xi) == len(pairs):
                E += 0.5 * prm.kt * float(np.dot(xi[on], xi[on]))
        for k, (axis, pos, sign) in enumerate(self.walls):
            delta = p.r - sign * (p.x[:, axis] - pos)
            on = delta > 0.0
            E += 0.5 * prm.kn * float(np.dot(delta[on], delta[on]))
            E += 0.5 * prm.kt * float(np.dot(self.xi_wall[on, k], self.xi_wall[on, k]))
        return E

    def substep(self, dt, force=None, accel=None):
        """One velocity-Verlet sub-step of ``dt`` [s].

        With a = (F_c + force)/M + accel, alpha = T/I:  x += dt v + dt^2 a/2; the contact forces at
        the new positions with the predicted velocities v + dt a (the dashpot's velocity, second
        order); v += dt (a_old + a_new)/2 (same for omega).  ``force`` (N, 2) [N] and ``accel`` (2,)
        [m/s^2] are constant over the step (drag, pressure gradient, gravity).  The contact force and
        torque at the end of the step are kept in ``self.F``, ``self.T``.

        Energy account: every body's kinetic energy changes over the step by exactly
        M (v1 - v0).(v1 + v0)/2 = (impulse).v_bar (and I (w1 - w0) w_bar), v_bar = (v0 + v1)/2, and
        the impulse of the step is h (F0 + F1)/2 plus the opening/closing corrections.  The part of
        it from the dissipative forces (normal dashpot, tangential force less its spring; the
        arrays ``D``, ``TD`` of :func:`contact_forces` and :func:`wall_forces`) does the work
        -[h (D0 + D1)/2 . v_bar + h (TD0 + TD1)/2 w_bar + dJ_dashpot . v_bar], which is added (with
        the sign of a loss) to :attr:`dissipated`, together with the spring energy that Coulomb
        sliding and opening contacts remove from the tangential springs.  So KE + elastic energy
        + dissipated is constant up to the work of the springs, which differs from the change of
        :meth:`elastic_energy` by the integration error of the step (second order), and e = 1
        without friction dissipates exactly nothing (``tests/pic/test_dem_energy.py``).
        """
        p = self.p
        if not self._fresh or len(self.F) != p.n:
            self.F, self.T = self.forces(0.0, (np.zeros((p.n, 2)), np.zeros(p.n)))
            self._fresh = True
        from cavitypde.pic import _compiled

        if _compiled.use_compiled() and p.n:
            return self._substep_compiled(dt, force, accel)
        D0, TD0 = self.D, self.TD
        w_old = p.w.copy()
        ext = np.zeros((p.n, 2)) if force is None else np.asarray(force, float)
        g = np.zeros(2) if accel is None else np.asarray(accel, float)
        a0 = (self.F + ext) / p.M[:, None] + g
        al0 = self.T / p.I
        dx = dt * p.v + (0.5 * dt * dt) * a0
        dth = dt * p.w + (0.5 * dt * dt) * al0
        p.x += dx
        if self.box is not None:
            for a in (0, 1):
                L = self.box[a]
                if L:
                    p.x[:, a] = self.origin[a] + np.mod(p.x[:, a] - self.origin[a], L)
        v_pred = p.v + dt * a0
        F, T = self.forces(dt, (dx, dth), v_pred, p.w + dt * al0)
        a1 = (F + ext) / p.M[:, None] + g
        v_old = p.v.copy()
        p.v += (0.5 * dt) * (a0 + a1)
        p.w += (0.5 * dt) * (al0 + T / p.I)
        Ev = self._opening_closing(p.x - dx, v_old, v_pred, dt)
        self.F, self.T = F, T
        vbar = 0.5 * (v_old + p.v)
        wbar = 0.5 * (w_old + p.w)
        work = 0.5 * dt * (float(np.sum((D0 + self.D) * vbar)) + float(np.dot(TD0 + self.TD, wbar)))
        if Ev is not None:
            work += float(np.sum(Ev * vbar))
        self.dissipated -= work
        self.n_substeps += 1

    def _substep_compiled(self, dt, force, accel):
        """:meth:`substep` by the two fused kernels of :mod:`cavitypde.pic._compiled` (the numpy
        formulation above is their oracle: ``tests/pic/test_pic_kernels.py``)."""
        from cavitypde.pic import _compiled as C

        p, prm = self.p, self.params
        n = p.n
        nt = C.apply_threads()
        ext = np.zeros((n, 2)) if force is None else np.ascontiguousarray(force, float)
        g = (0.0, 0.0) if accel is None else (float(accel[0]), float(accel[1]))
        c = self._cache
        scr = c.get("scratch")
        if scr is None or scr[0].shape[0] != n:        # per-parcel scratch, reused while n holds
            scr = c["scratch"] = tuple(np.empty((n, 2)) for _ in range(4)) + tuple(
                np.empty(n) for _ in range(5)) + (np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)))
        dx, a0, v_pred, x_old, dth, al0, w_pred, plw, wk, Jev, Ev, v_old = scr
        nl = self.nlist
        has_ref = nl.x_ref is not None and len(nl.x_ref) == n
        bx, by = (float(self.box[0]), float(self.box[1])) if self.box is not None else (0.0, 0.0)
        d2 = C.compiled_predict_kernel(p.x, p.v, p.w, self.F, self.T, ext, g[0], g[1], p.M, p.I,
                                       float(dt), bx, by, float(self.origin[0]),
                                       float(self.origin[1]), nl.x_ref if has_ref else p.x, has_ref,
                                       dx, dth, a0, al0, v_pred, w_pred, x_old, v_old)
        if not has_ref or d2 > (0.5 * nl.skin) ** 2:
            old_pairs = nl.pairs
            pairs = nl.build(p.x, p.r)
            self.xi = carry_history(old_pairs, self.xi, pairs, n)
            self._eta = self._pair_damping(pairs) if len(pairs) else np.zeros(0)
        pairs = nl.pairs
        if c.get("src") is not pairs and len(pairs):     # (a new list: the kernels index without a wrap)
            lo_, hi_ = int(np.min(pairs)), int(np.max(pairs))
            if lo_ < 0 or hi_ >= n:
                raise ValueError(f"DEM pair list: parcel indices {lo_}..{hi_} outside 0..{n - 1}")
        if self._eta is None or len(self._eta) != len(pairs):       # list set from outside
            self._eta = self._pair_damping(pairs) if len(pairs) else np.zeros(0)
        if self._eta_w is None or len(self._eta_w) != n:
            self._eta_w = damping_from_restitution(prm.kn, p.M, prm.restitution)
        eta = self._eta if len(pairs) else np.zeros(0)
        if c.get("eta") is not eta or c.get("eta_w") is not self._eta_w or c.get("src") is not pairs \
                or c.get("n") != n or c.get("nt") != nt:
            sq = math.sqrt(prm.kt_ratio / 3.0)
            pr = np.ascontiguousarray(pairs, np.intp).reshape(-1, 2)
            P = len(pr)
            # (two tasks need the list sorted by i with i < j, as every builder makes it; a list
            # set from outside in another order runs as one task, which takes any order)
            ordered = P == 0 or bool(np.all(pr[:, 0] < pr[:, 1]) and np.all(pr[1:, 0] >= pr[:-1, 0]))
            split = _task_split(pr, n, nt) if ordered else n
            k_split = int(np.searchsorted(pr[:, 0], split, side="left")) if ordered and P else P
            c.update(eta=eta, eta_t=eta * sq, eta_w=self._eta_w, eta_tw=self._eta_w * sq, src=pairs,
                     pairs=pr, split=split, k_split=k_split, pl=np.empty(P), n=n, nt=nt)
        if c.get("walls") is None:
            c["walls"] = (np.array([w_[0] for w_ in self.walls], dtype=np.intp),
                          np.array([w_[1] for w_ in self.walls], dtype=float),
                          np.array([w_[2] for w_ in self.walls], dtype=float))
        wa, wp, ws = c["walls"]
        nw = len(self.walls)
        F1, D1 = np.empty((n, 2)), np.empty((n, 2))     # the kernel writes every element
        T1, TD1 = np.empty(n), np.empty(n)
        xi_out = np.empty(len(pairs))
        xiw_out = np.empty((n, nw))
        xi_in = self.xi if len(self.xi) == len(pairs) else np.zeros(len(pairs))
        plastic, work = C.compiled_correct_kernel(
            p.x, p.v, p.w, p.r, p.M, p.I, c["pairs"], eta, c["eta_t"], xi_in,
            float(prm.kn), float(prm.kt), float(prm.mu), bx, by, wa, wp, ws, self._eta_w,
            c["eta_tw"], np.ascontiguousarray(self.xi_wall, float), dx, dth, v_pred, w_pred, x_old,
            v_old, a0, al0, ext, g[0], g[1], float(dt), self.D, self.TD, c["split"], c["k_split"],
            c["pl"], plw, wk, F1, T1, D1, TD1, xi_out, xiw_out, Jev, Ev)
        self.xi, self.xi_wall = xi_out, xiw_out
        self.F, self.T, self.D, self.TD = F1, T1, D1, TD1
        self.dissipated += plastic - work
        self.n_substeps += 1

    def _opening_closing(self, x_old, v_old, v_pred, h):
        r"""Second-order treatment of contacts that open or close inside the step.

        The dashpot force -eta v_n does not vanish at zero overlap, so the normal force jumps when a
        contact closes or opens, and the trapezoidal rule of the Verlet step would make the
        restitution first order in h (a 23 % error for e = 0.1 at t_c/20).  For each contact whose
        overlap changes sign in the step, the fraction s of the step spent before closing (or before
        opening) follows from the linear interpolation of the overlap, and the normal impulse of the
        step is replaced by the trapezoid over the part in contact:

        closing:  (1 - s) h (F_close + F_n1)/2 instead of h F_n1/2,   F_close = -eta v_n(start);
        opening:  s h (F_n0 + F_open)/2 instead of h F_n0/2,          F_open = -eta v_n(predicted end);

        applied as equal and opposite velocity corrections along n (momentum conserved exactly).
        Returns the dashpot part of these corrections per parcel (N, 2) [N s] (None if no event):
        closing (1 - s) h (-eta v_n0 - eta v_n1)/2 + h eta v_n1/2, opening
        s h (-eta v_n0 - eta v_n1)/2 + h eta v_n0/2.
        """
        p, prm = self.p, self.params
        pairs = self.nlist.pairs
        x_new = p.x
        Ev = None
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            d0 = min_image(x_old[j] - x_old[i], self.box)
            d1 = min_image(x_new[j] - x_new[i], self.box)
            l0 = np.sqrt(np.einsum("ij,ij->i", d0, d0))
            l1 = np.sqrt(np.einsum("ij,ij->i", d1, d1))
            rs = p.r[i] + p.r[j]
            del0, del1 = rs - l0, rs - l1
            ev = np.nonzero((del0 > 0) != (del1 > 0))[0]
            if len(ev):
                i, j, eta = i[ev], j[ev], self._eta[ev]
                n = d1[ev] / l1[ev, None]
                dJ = self._event_impulse(del0[ev], del1[ev], n, v_old[j] - v_old[i],
                                         v_pred[j] - v_pred[i], eta, h)
                N = p.n
                for a in (0, 1):
                    p.v[:, a] += (np.bincount(j, dJ * n[:, a], N) - np.bincount(i, dJ * n[:, a], N)) / p.M
                dD = self._event_dashpot(del0[ev], del1[ev], n, v_old[j] - v_old[i],
                                         v_pred[j] - v_pred[i], eta, h)
                Ev = np.zeros((N, 2))
                for a in (0, 1):
                    Ev[:, a] += np.bincount(j, dD * n[:, a], N) - np.bincount(i, dD * n[:, a], N)
        for axis, pos, sign in self.walls:
            del0 = p.r - sign * (x_old[:, axis] - pos)
            del1 = p.r - sign * (x_new[:, axis] - pos)
            ev = np.nonzero((del0 > 0) != (del1 > 0))[0]
            if len(ev):
                n = np.zeros((len(ev), 2))
                n[:, axis] = sign
                dJ = self._event_impulse(del0[ev], del1[ev], n, v_old[ev], v_pred[ev],
                                         self._eta_w[ev], h)
                p.v[ev] += dJ[:, None] * n / p.M[ev, None]
                dD = self._event_dashpot(del0[ev], del1[ev], n, v_old[ev], v_pred[ev],
                                         self._eta_w[ev], h)
                if Ev is None:
                    Ev = np.zeros((p.n, 2))
                Ev[ev] += dD[:, None] * n
        return Ev

    @staticmethod
    def _event_dashpot(del0, del1, n, dv0, dv1, eta, h):
        """The dashpot part of :meth:`_event_impulse` (see :meth:`_opening_closing`)."""
        vn0 = np.einsum("ij,ij->i", dv0, n)
        vn1 = np.einsum("ij,ij->i", dv1, n)
        closing = del1 > 0
        s = del0 / (del0 - del1)
        both = -eta * (vn0 + vn1)
        return np.where(closing, (1.0 - s) * h * 0.5 * both + 0.5 * h * eta * vn1,
                        s * h * 0.5 * both + 0.5 * h * eta * vn0)

    def _event_impulse(self, del0, del1, n, dv0, dv1, eta, h):
        kn = self.params.kn
        vn0 = np.einsum("ij,ij->i", dv0, n)
        vn1 = np.einsum("ij,ij->i", dv1, n)
        closing = del1 > 0
        s = del0 / (del0 - del1)                       # fraction of the step before the sign change
        F0 = kn * del0 - eta * vn0
        F1 = kn * del1 - eta * vn1
        return np.where(closing, (1.0 - s) * h * 0.5 * (-eta * vn0 + F1) - 0.5 * h * F1,
                        s * h * 0.5 * (F0 - eta * vn1) - 0.5 * h * F0)

    def run(self, t_end, dt=None, force=None, accel=None):
        """Sub-steps of at most ``dt`` (default :meth:`dt_max`) up to ``t_end`` [s]; returns the count."""
        dt = self.dt_max() if dt is None else dt
        n = max(1, math.ceil(t_end / dt - 1e-9))
        h = t_end / n
        for _ in range(n):
            self.substep(h, force, accel)
        return n
