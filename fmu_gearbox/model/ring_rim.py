"""The flexible ring's rim (issue 15, part A): a curved Timoshenko beam around the circle, its
supports in the housing frame, and its reduction to one diagonal set of modal coordinates.

Frame and signs (housing frame, the ring is fixed there): the angle theta is measured from the
housing x axis, positive about +z. At the neutral axis (radius R) a point moves by
``u_r`` [m] along e_r(theta) (outward positive) and ``u_t`` [m] along e_t(theta) (towards
increasing theta), and its cross-section turns by ``psi`` [rad] about +z. A point of the same
section at radius r (a tooth contact point inside the rim, or a support outside it) is carried by
the section as by a rigid link, so

    u_r(r) = u_r,    u_t(r) = u_t - (R - r) * psi.

(A rigid rotation phi of the whole rim has u_t = R phi and psi = phi, so u_t(r) = r phi.)

Model (docs/model.md, "Flexible ring: the rim model and its reduction"):

* Elements: three-node isoparametric curved Timoshenko beam elements (quadratic interpolation of
  the Cartesian displacement, of the section rotation and of the geometry), extensible and
  shear-deformable; membrane, shear and bending strains are integrated at the two Gauss points
  (uniform reduced integration: free of membrane and shear locking and, with 6 strain samples
  for 9 - 3 deformation DOF, of spurious zero-energy modes). Because the geometry is
  interpolated like the displacement, rigid motions are exactly strain-free, so support
  reactions balance the applied loads exactly. Mass is consistent (three Gauss points) with
  translational and rotary inertia; the teeth add mass and rotary inertia per unit length and
  no stiffness (the coupling of tooth mass offset from the neutral axis is neglected).
* Supports: ``n_supports`` discrete radial and tangential springs at equally spaced angles
  ``support_angle0 + 2 pi k / n_supports``, attached at radius ``support_radius`` by a rigid link
  to the section (so the tangential spring sees u_t - (R - R_s) psi); or, with
  ``n_supports = 0``, an elastic foundation of k_r, k_t [N/m per m of circumference at R_s]
  integrated consistently over every element.
* Reduction: modal truncation plus a static correction, orthogonalised into ONE diagonal set of
  ``n_modes`` coordinates (unit modal mass, stiffness omega^2): see :func:`rim_modes`.

Layer 3 (model): imports errors, numpy, scipy and threadpoolctl only.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import pi

import numpy as np
from scipy import sparse
from scipy.linalg import cho_factor, cho_solve, eigh
from threadpoolctl import threadpool_limits

from ..errors import ConfigError

# shear coefficient of the rectangular rim section (the classical 5/6 of Timoshenko beam theory)
SHEAR_COEFFICIENT = 5.0 / 6.0
# tabulation density of the mode shapes: grid points per element (the contract asks >= 8)
GRID_PER_ELEMENT = 8
# Gauss points on [-1, 1]: two for the stiffness (reduced), three for the mass (consistent)
_G2 = (np.array([-1.0, 1.0]) / np.sqrt(3.0), np.array([1.0, 1.0]))
_G3 = (np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)]), np.array([5.0, 8.0, 5.0]) / 9.0)


@dataclass(frozen=True)
class RimSpec:
    """The rim, its teeth and its supports, all SI.

    radius_neutral R [m] (root radius + thickness/2), thickness h [m] (radial), width b [m]
    (axial), E [Pa], nu [-], rho [kg/m^3]; tooth_mass_per_length [kg/m] and
    tooth_inertia_per_length [kg m] (rotary inertia about the neutral axis, per metre of
    circumference) of the teeth; elements (curved beam elements, 2 nodes each);
    n_supports (0: elastic foundation all round), support_radius R_s [m] (0: at R),
    support_angle0 [rad], k_radial, k_tangential [N/m per support, or N/m per m of circumference
    at R_s for the foundation]; n_modes = total order of the reduced model.
    """

    radius_neutral: float
    thickness: float
    width: float
    E: float
    nu: float
    rho: float
    tooth_mass_per_length: float
    tooth_inertia_per_length: float = 0.0
    elements: int = 72
    n_supports: int = 0
    support_radius: float = 0.0
    support_angle0: float = 0.0
    k_radial: float = 0.0
    k_tangential: float = 0.0
    n_modes: int = 50


@dataclass(frozen=True)
class RimModes:
    """The reduced rim in the housing frame (angle from the housing x axis, positive about +z).

    omega (m,) [rad/s] ascending, supports included; angles (n_a,) uniform on [0, 2 pi);
    shapes (n_a, m, 3): per unit modal coordinate (unit modal mass), at the neutral axis,
    u_r [m], u_t [m] (along +theta), psi [rad] (about +z); radius R [m]; support_angles (n_s,)
    [rad]; support_force (n_s, 2, m): radial and tangential force [N] of support k ON THE RIM
    per unit modal coordinate (static spring force -k u at the support point); full_freqs
    [rad/s]: the first frequencies of the unreduced model.
    """

    omega: np.ndarray
    angles: np.ndarray
    shapes: np.ndarray
    radius: float
    support_angles: np.ndarray
    support_force: np.ndarray
    full_freqs: np.ndarray
    # (n_a, 3, 3), optional extra beyond the contract: the residual flexibility the m coordinates
    # miss, G_res(theta, theta) [m/N, m/(N m), rad/(N m)] for point loads (F_r, F_t, moment M_z)
    # at the neutral axis at each grid angle; a quasi-static compliance to add in series at a
    # contact (docs/model.md); for a point at radius r use T G_res T^T, T = [[1,0,0],[0,1,-(R-r)]]
    residual: np.ndarray | None = None


@dataclass(frozen=True)
class RimDofs:
    """DOF layout of the unreduced model: node i at angle node_angles[i] [rad] carries global
    DOF 3 i + 0 (u_r [m]), 3 i + 1 (u_t [m]), 3 i + 2 (psi [rad]). Element e spans nodes
    2e, 2e+1, 2e+2 (mod n_nodes); nodes are equally spaced, node 0 at theta = 0."""

    node_angles: np.ndarray
    n_dof: int
    components: tuple = ("u_r", "u_t", "psi")


@dataclass(frozen=True)
class RimField:
    """A displacement field of the unreduced model: nodal DOF vector u (layout RimDofs) and the
    support forces on the rim, support_force (n_s, 2) [N] (radial, tangential)."""

    u: np.ndarray
    dofs: RimDofs
    support_force: np.ndarray
    spec: RimSpec

    def at(self, theta, radius: float | None = None) -> np.ndarray:
        """u_r [m], u_t [m], psi [rad] at angles theta [rad], (len(theta), 3); with ``radius``
        r [m], u_t is that of the point at r of the section, u_t - (R - r) psi."""
        theta = np.atleast_1d(np.asarray(theta, float))
        out = (_interp(self.spec, theta) @ self.u).reshape(len(theta), 3)
        if radius is not None:
            out = out.copy()
            out[:, 1] -= (self.spec.radius_neutral - radius) * out[:, 2]
        return out


# ------------------------------------------------------------------------------------------
# validation and section properties

def _validate(spec: RimSpec) -> None:
    """ConfigError naming field, value and rule for an unusable RimSpec."""
    def bad(field, rule):
        raise ConfigError(f"ring rim: {field} = {getattr(spec, field)!r}: {rule}")
    for f in ("radius_neutral", "thickness", "width", "E", "rho"):
        if not np.isfinite(getattr(spec, f)) or getattr(spec, f) <= 0.0:
            bad(f, "must be a finite number > 0")
    if spec.thickness >= spec.radius_neutral:
        bad("thickness", f"must be < radius_neutral = {spec.radius_neutral}")
    if not (-1.0 < spec.nu < 0.5):
        bad("nu", "must be in (-1, 0.5)")
    for f in ("tooth_mass_per_length", "tooth_inertia_per_length", "support_radius",
              "k_radial", "k_tangential"):
        if not np.isfinite(getattr(spec, f)) or getattr(spec, f) < 0.0:
            bad(f, "must be a finite number >= 0")
    if not np.isfinite(spec.support_angle0):
        bad("support_angle0", "must be finite")
    if int(spec.elements) != spec.elements or spec.elements < 8:
        bad("elements", "must be an integer >= 8")
    if int(spec.n_supports) != spec.n_supports or spec.n_supports < 0:
        bad("n_supports", "must be an integer >= 0")
    n_dof = 6 * int(spec.elements)
    if int(spec.n_modes) != spec.n_modes or not (6 <= spec.n_modes <= n_dof // 2):
        bad("n_modes", f"must be an integer in [6, {n_dof // 2}] (half the {n_dof} rim DOF)")


def _section(spec: RimSpec):
    """EA [N], kappa G A [N], EI [N m^2], mass mu [kg/m] and rotary inertia j [kg m] per metre."""
    A = spec.thickness * spec.width
    I = spec.width * spec.thickness ** 3 / 12.0
    G = spec.E / (2.0 * (1.0 + spec.nu))
    mu = spec.rho * A + spec.tooth_mass_per_length
    j = spec.rho * I + spec.tooth_inertia_per_length
    return spec.E * A, SHEAR_COEFFICIENT * G * A, spec.E * I, mu, j


def _support_radius(spec: RimSpec) -> float:
    """R_s [m]: support_radius, or R when it is 0."""
    return spec.support_radius if spec.support_radius > 0.0 else spec.radius_neutral


def support_angles(spec: RimSpec) -> np.ndarray:
    """Angles [rad] of the discrete supports in the housing frame, in [0, 2 pi)."""
    k = np.arange(int(spec.n_supports))
    return np.mod(spec.support_angle0 + 2.0 * pi * k / max(int(spec.n_supports), 1), 2.0 * pi)


# ------------------------------------------------------------------------------------------
# element

def _lagrange(xi):
    """Quadratic Lagrange shape functions and their derivatives at xi, each (len(xi), 3)."""
    xi = np.asarray(xi, float)[:, None]
    N = np.hstack([0.5 * xi * (xi - 1.0), 1.0 - xi ** 2, 0.5 * xi * (xi + 1.0)])
    dN = np.hstack([xi - 0.5, -2.0 * xi, xi + 0.5])
    return N, dN


def _element_kinematics(R: float, dth: float, xi):
    """For the element spanning [-dth/2, dth/2] (nodes at -dth/2, 0, dth/2 on the circle R):
    at local points xi, the 2x9 Cartesian displacement interpolation Nu, the 9-row psi
    interpolation Npsi, their s-derivatives, the unit tangent t, the normal n = ez x t and the
    Jacobian ds/dxi. Nodal DOF are the nodes' own polar components (u_r, u_t, psi)."""
    th = np.array([-0.5, 0.0, 0.5]) * dth
    X = R * np.stack([np.cos(th), np.sin(th)], axis=1)                  # (3, 2)
    er = np.stack([np.cos(th), np.sin(th)], axis=1)
    et = np.stack([-np.sin(th), np.cos(th)], axis=1)
    N, dN = _lagrange(xi)
    dX = dN @ X                                                          # (g, 2)
    J = np.linalg.norm(dX, axis=1)
    t = dX / J[:, None]
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)
    g = len(J)
    Nu = np.zeros((g, 2, 9))
    dNu = np.zeros((g, 2, 9))
    Npsi = np.zeros((g, 9))
    dNpsi = np.zeros((g, 9))
    for k in range(3):
        for c in range(2):
            Nu[:, c, 3 * k] = N[:, k] * er[k, c]
            Nu[:, c, 3 * k + 1] = N[:, k] * et[k, c]
            dNu[:, c, 3 * k] = dN[:, k] * er[k, c] / J
            dNu[:, c, 3 * k + 1] = dN[:, k] * et[k, c] / J
        Npsi[:, 3 * k + 2] = N[:, k]
        dNpsi[:, 3 * k + 2] = dN[:, k] / J
    return Nu, dNu, Npsi, dNpsi, t, n, J


def _element_matrices(spec: RimSpec):
    """Element stiffness (beam + foundation) and consistent mass, 9x9, in nodal polar DOF.
    Every element is the same in its nodes' polar frames, so one element serves all."""
    EA, GAk, EI, mu, j = _section(spec)
    R = spec.radius_neutral
    dth = 2.0 * pi / spec.elements
    # beam: membrane eps = t.u', shear gamma = n.u' - psi, curvature kappa = psi'
    xi, w = _G2
    Nu, dNu, Npsi, dNpsi, t, n, J = _element_kinematics(R, dth, xi)
    B_eps = np.einsum("gc,gcd->gd", t, dNu)
    B_gam = np.einsum("gc,gcd->gd", n, dNu) - Npsi
    B_kap = dNpsi
    wJ = w * J
    K = (np.einsum("g,gi,gj->ij", wJ * EA, B_eps, B_eps)
         + np.einsum("g,gi,gj->ij", wJ * GAk, B_gam, B_gam)
         + np.einsum("g,gi,gj->ij", wJ * EI, B_kap, B_kap))
    xi, w = _G3
    Nu, dNu, Npsi, dNpsi, t, n, J = _element_kinematics(R, dth, xi)
    wJ = w * J
    M = (np.einsum("g,gci,gcj->ij", wJ * mu, Nu, Nu)
         + np.einsum("g,gi,gj->ij", wJ * j, Npsi, Npsi))
    if spec.n_supports == 0 and (spec.k_radial > 0.0 or spec.k_tangential > 0.0):
        # foundation per metre of the circumference at R_s: ds_s = (R_s / R) ds
        Rs = _support_radius(spec)
        Nr = np.einsum("gc,gcd->gd", -n, Nu)                     # e_r = -n (outward normal)
        Nt = np.einsum("gc,gcd->gd", t, Nu) - (R - Rs) * Npsi    # rigid link to R_s
        wJs = wJ * Rs / R
        K = K + (np.einsum("g,gi,gj->ij", wJs * spec.k_radial, Nr, Nr)
                 + np.einsum("g,gi,gj->ij", wJs * spec.k_tangential, Nt, Nt))
    return K, M


def _element_dofs(n_el: int) -> np.ndarray:
    """(n_el, 9) global DOF indices of every element."""
    n_nodes = 2 * n_el
    nodes = (2 * np.arange(n_el)[:, None] + np.arange(3)[None, :]) % n_nodes
    return (3 * nodes[:, :, None] + np.arange(3)[None, None, :]).reshape(n_el, 9)


def _interp(spec: RimSpec, theta: np.ndarray) -> sparse.csr_matrix:
    """Sparse (3 len(theta), n_dof) matrix giving, in rows 3p + (0, 1, 2), u_r, u_t, psi at the
    neutral axis at angle theta[p] [rad] from the nodal DOF: the element's Cartesian
    interpolation projected on the polar basis of theta (so rigid translations are exact)."""
    n_el = int(spec.elements)
    dth = 2.0 * pi / n_el
    th = np.mod(np.asarray(theta, float), 2.0 * pi)
    e = np.minimum((th // dth).astype(int), n_el - 1)
    xi = 2.0 * (th - e * dth) / dth - 1.0
    N, _ = _lagrange(xi)
    dofs = _element_dofs(n_el)[e]                                       # (p, 9)
    rows, cols, vals = [], [], []
    base = 3 * np.arange(len(th))
    for k in range(3):
        thk = (e + 0.5 * k) * dth                                       # node k's angle
        c = N[:, k] * np.cos(th - thk)   # e_r(k).e_r(theta) = e_t(k).e_t(theta)
        sn = N[:, k] * np.sin(th - thk)  # e_t(k).e_r(theta) = sn, e_r(k).e_t(theta) = -sn
        ir, it, ip = dofs[:, 3 * k], dofs[:, 3 * k + 1], dofs[:, 3 * k + 2]
        for r, cidx, v in ((0, ir, c), (0, it, sn), (1, ir, -sn), (1, it, c), (2, ip, N[:, k])):
            rows.append(base + r)
            cols.append(cidx)
            vals.append(v)
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(3 * len(th), 6 * n_el))


def _interp_dense(spec: RimSpec, theta) -> np.ndarray:
    """_interp as a dense (len(theta), 3, n_dof) array (for a few points)."""
    theta = np.atleast_1d(np.asarray(theta, float))
    return _interp(spec, theta).toarray().reshape(len(theta), 3, -1)


def _support_operator(spec: RimSpec) -> np.ndarray:
    """(n_s, 2, n_dof): radial and tangential displacement of the support points at R_s."""
    P = _interp_dense(spec, support_angles(spec))
    Rs = _support_radius(spec)
    S = P[:, :2, :].copy()
    S[:, 1, :] -= (spec.radius_neutral - Rs) * P[:, 2, :]
    return S


# ------------------------------------------------------------------------------------------
# the unreduced model

def rim_matrices(spec: RimSpec) -> tuple[np.ndarray, np.ndarray, RimDofs]:
    """Full FE mass M [kg, kg m^2] and stiffness K [N/m, ...] (dense, n_dof x n_dof, supports
    included) and the DOF layout."""
    _validate(spec)
    n_el = int(spec.elements)
    n_dof = 6 * n_el
    Ke, Me = _element_matrices(spec)
    idx = _element_dofs(n_el)
    K = np.zeros((n_dof, n_dof))
    M = np.zeros((n_dof, n_dof))
    rr, cc = idx[:, :, None], idx[:, None, :]
    np.add.at(K, (np.broadcast_to(rr, (n_el, 9, 9)), np.broadcast_to(cc, (n_el, 9, 9))), Ke)
    np.add.at(M, (np.broadcast_to(rr, (n_el, 9, 9)), np.broadcast_to(cc, (n_el, 9, 9))), Me)
    if spec.n_supports > 0:
        S = _support_operator(spec)
        kd = np.array([spec.k_radial, spec.k_tangential])
        K += np.einsum("kci,c,kcj->ij", S, kd, S)
    K = 0.5 * (K + K.T)
    M = 0.5 * (M + M.T)
    return M, K, RimDofs(np.arange(2 * n_el) * pi / n_el, n_dof)


def _load_vector(spec: RimSpec, angles, F_r, F_t, r_load) -> np.ndarray:
    """Nodal load vector of point forces F_r (outward), F_t (along +theta) [N] at angles [rad],
    applied at radius r_load [m] of the section (virtual work with u_t(r) = u_t - (R-r) psi)."""
    angles = np.atleast_1d(np.asarray(angles, float))
    F_r = np.broadcast_to(np.asarray(F_r, float), angles.shape)
    F_t = np.broadcast_to(np.asarray(F_t, float), angles.shape)
    P = _interp_dense(spec, angles)
    r = spec.radius_neutral if r_load is None else r_load
    return (F_r @ P[:, 0, :] + F_t @ (P[:, 1, :] - (spec.radius_neutral - r) * P[:, 2, :]))


def _require_supports(spec: RimSpec) -> None:
    """ConfigError unless the rim is supported: a static solve needs some k > 0."""
    if spec.k_radial <= 0.0 and spec.k_tangential <= 0.0:
        raise ConfigError("ring rim: k_radial = k_tangential = 0: a static solve needs supports")


def rim_static(spec: RimSpec, angles, F_r, F_t, r_load: float | None = None) -> RimField:
    """Static displacement of the unreduced rim under point forces F_r (outward) and F_t (along
    +theta) [N] at angles [rad] (housing frame), applied at radius r_load [m] (default R, the
    neutral axis). The rim must be supported (some k > 0)."""
    M, K, dofs = rim_matrices(spec)
    _require_supports(spec)
    f = _load_vector(spec, angles, F_r, F_t, r_load)
    u = np.linalg.solve(K, f)
    return RimField(u, dofs, _support_reaction(spec) @ u if spec.n_supports else
                    np.zeros((0, 2)), spec)


_FACTOR_CACHE: dict = {}  # RimSpec -> (Cholesky factor of K, dofs): the zones of one rim


def _stiffness_factor(spec: RimSpec):
    """Cholesky factor of the supported rim's K and its DOF layout (cached for the last few
    specs: every ring flank's zone, and the model's second assembly, solve with the same K)."""
    if spec not in _FACTOR_CACHE:
        _require_supports(spec)
        _, K, dofs = rim_matrices(spec)
        if len(_FACTOR_CACHE) >= 4:
            _FACTOR_CACHE.pop(next(iter(_FACTOR_CACHE)))
        _FACTOR_CACHE[spec] = (cho_factor(K), dofs)
    return _FACTOR_CACHE[spec]


def zone_static(spec: RimSpec, centers, offsets, n_r, n_t, radii, weights
                ) -> tuple[np.ndarray, np.ndarray]:
    """The unreduced rim under a unit load spread over a contact zone, for each zone centre.

    The zone is the flank's path of contact: points at angles ``centers[c] + offsets[s]``
    [rad] and radii ``radii[s]`` [m] of the section, each carrying the share ``weights[s]``
    (summing to 1) of a unit force in the in-plane direction (``n_r[s]``, ``n_t[s]``) (radial
    outward, tangential along +theta at that point). Returns, per centre, the weighted mean
    approach of the zone's points along their directions under that load, c [m/N] (the zone's
    static compliance, = b^T K^-1 b, b the load vector), and the radial deflection at the
    neutral axis at the centre angle, u_r [m/N]. One Cholesky factorisation serves all
    centres (BLAS on one thread, as rim_modes)."""
    centers = np.asarray(centers, float)
    offsets = np.asarray(offsets, float)
    w = np.asarray(weights, float)
    n_c, n_s = len(centers), len(offsets)
    R = spec.radius_neutral
    with threadpool_limits(limits=1, user_api="blas"):
        fac, dofs = _stiffness_factor(spec)
        B = np.zeros((n_c, dofs.n_dof))
        for s in range(n_s):  # one sparse interpolation per zone point, over all centres
            P = _interp(spec, centers + offsets[s])
            row = (n_r[s] * P[0::3] + n_t[s] * (P[1::3] - (R - radii[s]) * P[2::3]))
            B += w[s] * row.toarray()
        X = cho_solve(fac, B.T)                                  # (n_dof, n_c)
        c = np.einsum("cd,dc->c", B, X)
        ur = np.einsum("cd,dc->c", _interp(spec, centers)[0::3].toarray(), X)
    return c, ur


def _support_reaction(spec: RimSpec) -> np.ndarray:
    """(n_s, 2, n_dof): force of each support on the rim [N] (radial, tangential) = -k u."""
    return -np.array([spec.k_radial, spec.k_tangential])[None, :, None] * _support_operator(spec)


# ------------------------------------------------------------------------------------------
# reduction

def _rigid_vectors(dofs: RimDofs, R: float) -> np.ndarray:
    """(n_dof, 3) nodal vectors of rigid translation x, y [1 m] and rotation about +z [1 rad]."""
    th = dofs.node_angles
    V = np.zeros((dofs.n_dof, 3))
    V[0::3, 0], V[1::3, 0] = np.cos(th), -np.sin(th)
    V[0::3, 1], V[1::3, 1] = np.sin(th), np.cos(th)
    V[1::3, 2], V[2::3, 2] = R, 1.0
    return V


def _n_corrections(spec: RimSpec) -> int:
    """How many of the n_modes coordinates are static corrections (the rest are true modes)."""
    return max(3, int(spec.n_modes) // 5)


def _reduce(spec: RimSpec):
    """omega (m,), nodal Ritz vectors (n_dof, m), full frequencies, dofs, the sparse grid
    interpolation matrix and the residual-flexibility table (n_a, 3, 3): see rim_modes."""
    M, K, dofs = rim_matrices(spec)
    lam, Phi = eigh(K, M)
    lam = np.maximum(lam, 0.0)
    m = int(spec.n_modes)
    m_c = _n_corrections(spec)
    m_k = m - m_c
    # do not split a degenerate pair between kept modes and residual
    while m_k > 3 and abs(lam[m_k] - lam[m_k - 1]) <= 1e-6 * lam[m_k]:
        m_k -= 1
    m_c = m - m_k
    Pr, lr = Phi[:, m_k:], lam[m_k:]
    # static correction, in residual-mode coordinates c (x = Pr c; Pr is M-orthonormal):
    # 1. the rigid motions' residuals, so rigid translation and rotation are in the span (the
    #    reduced supports then balance the loads exactly);
    Rv = _rigid_vectors(dofs, spec.radius_neutral)
    Vr = Pr.T @ (M @ Rv)
    keep = np.linalg.norm(Vr, axis=0) > 1e-6 * np.sqrt(np.einsum("di,de,ei->i", Rv, M, Rv))
    C = [Vr[:, keep]] if keep.any() else []
    # 2. the dominant residual static responses to unit point loads at every node (radial,
    #    tangential, and a moment h [N m], that of a unit force at the lever arm of a tooth
    #    contact): principal vectors of the residual compliance G = S Pr lr^-1 Pr^T S
    #    -> c = lr^-1/2 u_i with A A^T u_i = s_i^2 u_i.
    s = np.ones(dofs.n_dof)
    s[2::3] = spec.thickness
    A = (Pr * s[:, None]).T / np.sqrt(lr)[:, None]                       # (n_r, n_dof)
    ev, U = np.linalg.eigh(A @ A.T)
    order = np.argsort(ev)[::-1]
    n_free = m_c - sum(c.shape[1] for c in C)
    C.append(U[:, order[:max(n_free, 0)]] / np.sqrt(lr)[:, None])
    Cm = np.hstack(C)
    # orthonormalise (identity mass in these coordinates), project, re-diagonalise
    Q, _ = np.linalg.qr(Cm)
    Q = Q[:, :m_c]
    mu, W = np.linalg.eigh((Q.T * lr) @ Q)
    Xc = Pr @ (Q @ W)
    basis = np.hstack([Phi[:, :m_k], Xc])
    om2 = np.concatenate([lam[:m_k], np.maximum(mu, 0.0)])
    order = np.argsort(om2, kind="stable")
    n_full = min(dofs.n_dof, 3 * m)
    # residual flexibility at the neutral axis on the grid: what the discarded modes carry
    # minus what the correction coordinates took over (both live in the residual space)
    n_a = GRID_PER_ELEMENT * int(spec.elements)
    P = _interp(spec, np.arange(n_a) * 2.0 * pi / n_a)
    BP = (P @ Pr).reshape(n_a, 3, -1)
    BX = (P @ Xc).reshape(n_a, 3, -1)
    res = (np.einsum("acj,adj->acd", BP / lr, BP)
           - np.einsum("acj,adj->acd", BX / np.maximum(mu, 1e-300), BX))
    return np.sqrt(om2[order]), basis[:, order], np.sqrt(lam[:n_full]), dofs, P, res


def rim_modes(spec: RimSpec) -> RimModes:
    """Reduced rim in the housing frame: n_modes diagonal coordinates with unit modal mass and
    stiffness omega^2 [rad/s]^2, shapes tabulated on GRID_PER_ELEMENT * elements angles.

    The Ritz basis is the lowest true modes plus a static (residual-flexibility) correction in
    the span of the discarded modes: the residuals of the three rigid motions and the dominant
    residual static responses to unit point loads at every node; the basis is projected on
    M and K and re-diagonalised. Modes keep their exact frequencies, a point load anywhere on
    the rim is reproduced up to the residual compliance the correction does not span.

    BLAS runs on one thread here: the matrices are small (a few hundred rows), and OpenBLAS's
    threads, on a loaded machine, turned 0.15 s into 1-5 s (benchmarks/run.py, fmu_init_s).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _rim_modes(spec)


def _rim_modes(spec: RimSpec) -> RimModes:
    """rim_modes on the calling threads' BLAS settings."""
    omega, basis, full, dofs, P, res = _reduce(spec)
    n_a = P.shape[0] // 3
    angles = np.arange(n_a) * 2.0 * pi / n_a
    shapes = np.ascontiguousarray((P @ basis).reshape(n_a, 3, -1).transpose(0, 2, 1))
    if spec.n_supports > 0:
        sf = np.einsum("kcd,dm->kcm", _support_reaction(spec), basis)
    else:
        sf = np.zeros((0, 2, len(omega)))
    return RimModes(omega, angles, shapes, spec.radius_neutral, support_angles(spec), sf, full,
                    res)


def shapes_at(modes: RimModes, theta) -> np.ndarray:
    """Mode shapes (len(theta), m, 3) at angles theta [rad] (any real values, taken mod 2 pi):
    u_r [m], u_t [m], psi [rad] per unit modal coordinate at the neutral axis.

    Periodic piecewise-cubic Lagrange interpolation of the table, with the four-point stencil
    kept inside one beam element (GRID_PER_ELEMENT grid intervals per element, element
    boundaries on grid points): the FE field is smooth inside an element and only C0 across
    its ends, so a stencil that straddles an element end would ring there (a global spline
    errs by ~1e-3 of the range at those kinks; this stays at ~1e-7)."""
    return _grid_interp(modes.shapes, theta)


def residual_at(modes: RimModes, theta, radius: float | None = None) -> np.ndarray:
    """Residual flexibility (len(theta), 3, 3) at angles theta [rad] for point loads
    (F_r, F_t, M_z) at the neutral axis [m/N, m/N, rad/(N m) ...], interpolated like
    shapes_at; with ``radius`` r [m] the (len(theta), 2, 2) flexibility for (F_r, F_t) at the
    point r of the section (T G T^T, T = [[1, 0, 0], [0, 1, -(R - r)]])."""
    G = _grid_interp(modes.residual, theta)
    if radius is None:
        return G
    T = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -(modes.radius - radius)]])
    return np.einsum("ac,pcd,bd->pab", T, G, T)


def _grid_interp(table: np.ndarray, theta) -> np.ndarray:
    """Interpolate a table (n_a, ...) on the uniform angle grid at theta (see shapes_at)."""
    theta = np.atleast_1d(np.asarray(theta, float))
    n_a = table.shape[0]
    h = 2.0 * pi / n_a
    x = np.mod(theta, 2.0 * pi) / h                      # grid coordinate
    j = np.minimum(np.floor(x).astype(int), n_a - 1)
    per = GRID_PER_ELEMENT if n_a % GRID_PER_ELEMENT == 0 else n_a
    e0 = (j // per) * per                                # first grid point of the element
    start = e0 + np.clip(j - e0 - 1, 0, per - 3)         # stencil start, inside the element
    t = x - start                                        # in [0, 3]
    w = np.ones((len(theta), 4))
    for a in range(4):
        for b in range(4):
            if a != b:
                w[:, a] *= (t - b) / (a - b)
    idx = np.mod(start[:, None] + np.arange(4)[None, :], n_a)
    return np.einsum("pk,pk...->p...", w, table[idx])
