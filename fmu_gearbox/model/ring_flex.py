"""Layer 3 — the flexible ring's coupling to the lumped model (issue 15, docs/model.md
"Flexible ring: the moving attachment").

The rim's structural model and its reduction live in :mod:`.ring_rim` (RimSpec, rim_modes,
shapes_at): m mass-normalised modal coordinates eta in the HOUSING frame (the supports are
fixed there and not isotropic), with M = I, K = diag(omega^2), C = diag(2 zeta omega). They are
appended to the lumped coordinates (after the bodies and flanges: index n0 + i). The ring
body keeps its axial and tilt coordinates (z, thx, thy) on the supports' axial stiffness;
its in-plane coordinates (x, y, thz) are taken out of the ring flanks' structure vectors, so
they carry nothing (they stay in the matrices on the condensed supports, inert, and are no
output): the rim's n = 0 and 1 modes are the ring's in-plane rigid motion.

Moving attachment: ring flank f, whose pitch point sits at carrier-frame angle theta_f and
radius r_c, attaches to the rim at housing angle phi_c + theta_f. Its approach gains
``sum_i a_fi(phi_c) eta_i`` with ``a_fi = n_r u_r,i + n_t (u_t,i - (R - r_c) psi_i)`` at that
angle, (n_r, n_t) the in-plane part of the flank normal in the rim's radial/tangential frame;
the forces go back through the transpose. The coefficients are tabulated per flank on a fine
uniform angle grid (interpolated in the kernel at the predicted carrier angle of every step).

Residual flexibility: the m modal coordinates miss part of a point load's local deflection
(the rim model's static correction leaves a residual flexibility, RimModes.residual). Each
ring flank gets a massless coordinate w_f after the modal ones, a spring of stiffness
1 / c_f(angle) in series with its mesh (c_f = a^T G a, G the residual flexibility for
(F_r, F_t) at the contact radius, a = (n_r, n_t)), quasi-static (no mesh damping on it).
Zone attachment (``[ring] attachment = "zone"``, the default): a flank's cells lie on its
path of contact, X(s) = P + s m for s in [s_lo, s_hi], which spans a few degrees of the rim.
Each cell at s sees the rim's approach a(s) . eta there (the beam shape functions at the
point's own angle and radius); the flank carries it as the weighted least-squares affine fit
a0 + a1 s over the path (weights: the tooth pair's stiffness per length k'(s)), a0 on the
flank's constant term and a1 on its s slope (columns 0 and 1 of its structure vectors). Its
residual spring is the unreduced rim's static compliance to a unit load spread over the path
with the same weights, averaged over the path, less what the modes carry of it
(ring_rim.zone_static). ``attachment = "pitch_point"``: the whole flank attaches at its pitch
point (a0 = a(0), no slope; residual = the point-load residual there), the first model; it
is also what constant-stiffness meshes get (their cells sit at the pitch point).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field, replace
from math import pi

import numpy as np

from ..config import StageConfig
from ..errors import ConfigError

RING = 1
TOOTH_FILL = 0.5  # share of the tooth annulus (root to tip circle) that is steel (assumption)
GRID_PER_ELEMENT = 8  # attachment-table points per element (linear interpolation in between)
ZONE_POINTS = 25  # samples of a flank's path of contact for the zone attachment

# The module providing RimSpec, rim_modes, shapes_at (the contract of model/ring_rim.py);
# tests may substitute a stand-in (tests/rim_standin.py).
RIM_BACKEND: object | None = None


def rim_backend():
    """The rim model module (RIM_BACKEND if set, else fmu_gearbox.model.ring_rim)."""
    if RIM_BACKEND is not None:
        return RIM_BACKEND
    try:
        return importlib.import_module("fmu_gearbox.model.ring_rim")
    except ImportError:
        raise ConfigError("ring.model = 'flexible' (rule: needs the rim model, module "
                          "fmu_gearbox.model.ring_rim, which this installation lacks)") from None


@dataclass(frozen=True)
class RingFlex:
    """The reduced rim and its attachment to the ring flanks (all SI)."""

    spec: object
    modes: object = field(repr=False)
    n0: int  # index of the first modal coordinate
    omega: np.ndarray  # (m,) rad/s
    zeta: float
    flanks: np.ndarray  # (Fr,) int: the ring flanks
    theta: np.ndarray  # (Fr,) carrier-frame angle of each flank's pitch point [rad]
    tab: np.ndarray  # (Fr, n_g + 1, m) attachment coefficients a_fi on the grid (periodic)
    # (Fr, n_g + 1, m) [1/m]: the coefficients' slope along s (zone attachment; zeros with
    # the pitch-point attachment)
    tab1: np.ndarray
    s_centroid: np.ndarray  # (Fr,) [m]: the weight centroid of each flank's zone (0: pitch point)
    ur_tab: np.ndarray  # (n_g + 1, m) radial deflection u_r,i at the neutral axis [m]
    # (n_res, n_g + 1): each ring flank's residual compliance c_f [m/N] on the grid (n_res = 0
    # without a residual table), and (n_res, n_g + 1) the neutral-axis radial deflection per
    # unit residual coordinate w_f [m/m] (for ring.u_r_at_p)
    ctab: np.ndarray
    ur_res: np.ndarray
    support_angles: np.ndarray  # (n_s,) housing frame [rad]
    support_force: np.ndarray  # (n_s, 2, m) radial / tangential force of support k on the rim
    support_radius: float
    # (3, m): the supports' (or foundation's) resultant on the rim per unit modal coordinate,
    # housing frame: F_x, F_y [N], M_z [N m]
    react: np.ndarray
    k_axial: float  # axial stiffness on the ring body's z [N/m]
    k_tilt: float  # tilt stiffness on its thx, thy [N m/rad]

    def coupling_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The kernel's coupling rows (kernel.rim): U column 3 f + c (int), the pitch point's
        carrier-frame angle [rad] and the coefficient table (rows, n_g + 1, m) of each row;
        the flanks' constant terms first, then their slopes along s (zone attachment)."""
        cols = [3 * self.flanks]
        th = [self.theta]
        tab = [self.tab]
        if self.slope:
            cols.append(3 * self.flanks + 1)
            th.append(self.theta)
            tab.append(self.tab1)
        return (np.concatenate(cols).astype(np.int64), np.ascontiguousarray(np.concatenate(th)),
                np.ascontiguousarray(np.concatenate(tab, 0)))

    @property
    def slope(self) -> bool:
        """Whether the flanks carry the rim's slope along s (the zone attachment)."""
        return bool(np.any(self.tab1 != 0.0))

    @property
    def n_modes(self) -> int:
        return len(self.omega)

    @property
    def n_res(self) -> int:
        """Number of residual coordinates (0 or one per ring flank)."""
        return self.ctab.shape[0]

    @property
    def n_coords(self) -> int:
        """All rim coordinates: modal, then residual."""
        return self.n_modes + self.n_res


def rim_spec(cfg: StageConfig, stage):
    """The RimSpec of a flexible-ring config: rim from the ring's root circle outward, teeth as
    mass (TOOTH_FILL of the tooth annulus) and rotary inertia about the neutral axis."""
    rg = cfg.ring
    rp = stage.rp
    h = rg.rim_thickness
    r_f, r_a = rp.r_f_a, rp.r_a_a
    R = r_f + 0.5 * h
    b = cfg.gear.face_width_ring
    rho = cfg.material.density
    # teeth per unit neutral-axis length: mass and rotary inertia about the neutral axis
    m_teeth = TOOTH_FILL * rho * b * (r_f ** 2 - r_a ** 2) / (2.0 * R)
    r_mid = 0.5 * (r_a + r_f)
    j_teeth = m_teeth * (R - r_mid) ** 2
    flex = rg.n_supports > 0
    r_s = rg.support_radius if rg.support_radius > 0.0 else r_f + h
    B = rim_backend()
    return B.RimSpec(radius_neutral=R, thickness=h, width=b, E=cfg.material.youngs_modulus,
                     nu=cfg.material.poisson, rho=rho, tooth_mass_per_length=m_teeth,
                     tooth_inertia_per_length=j_teeth, elements=rg.elements,
                     n_supports=rg.n_supports, support_radius=r_s,
                     support_angle0=0.0,
                     k_radial=rg.support_k_radial if flex else rg.foundation_k_radial,
                     k_tangential=rg.support_k_tangential if flex else rg.foundation_k_tangential,
                     n_modes=rg.n_modes), r_s


_MODES_CACHE: dict = {}  # (backend, spec) -> RimModes: assembly runs twice per build_model


# (backend, spec, residual?, zone geometry) -> one flank's zone tables: the planets' drive
# (back) flanks share their geometry relative to the pitch point, and build_model assembles twice
_ZONE_CACHE: dict = {}


def reduced_rim(spec):
    """rim_modes(spec) of the backend, cached for the last few specs (a reduction costs
    seconds; analysis.damping.build_model assembles every model twice)."""
    B = rim_backend()
    key = (id(B), spec)
    if key not in _MODES_CACHE:
        if len(_MODES_CACHE) >= 4:
            _MODES_CACHE.pop(next(iter(_MODES_CACHE)))
        _MODES_CACHE[key] = B.rim_modes(spec)
    return _MODES_CACHE[key]


def flank_zone(flanks, f: int, n_points: int = ZONE_POINTS) -> dict:
    """Flank f's path of contact as seen by the rim: samples s [m] (X = P + s m, P the pitch
    point), trapezoidal weights w (sum 1) times the pair stiffness per length k'(s) (uniform
    for constant-stiffness meshes), the points' angle from the pitch point's dth [rad] and
    radius r [m] (carrier frame), and the in-plane normal's radial and tangential
    components n_r, n_t in each point's polar frame."""
    s = np.linspace(float(flanks.s_lo[f]), float(flanks.s_hi[f]), n_points)
    w = np.full(n_points, 1.0)
    w[[0, -1]] = 0.5
    k = np.asarray(flanks.tab_k[f], float)
    if np.any(k > 0.0):
        s_tab = float(flanks.tab_s0[f]) + float(flanks.tab_ds[f]) * np.arange(len(k))
        w = w * np.interp(s, s_tab, k)
    w = w / w.sum()
    P = np.asarray(flanks.pitch_point[f], float)[:2]
    m = np.asarray(flanks.m_hat[f], float)[:2]
    n = np.asarray(flanks.normal[f], float)[:2]
    X = P[None, :] + s[:, None] * m[None, :]
    ang = np.arctan2(X[:, 1], X[:, 0])
    dth = np.angle(np.exp(1j * (ang - np.arctan2(P[1], P[0]))))
    n_r = n[0] * np.cos(ang) + n[1] * np.sin(ang)
    n_t = -n[0] * np.sin(ang) + n[1] * np.cos(ang)
    return dict(s=s, w=w, dth=dth, r=np.hypot(X[:, 0], X[:, 1]), n_r=n_r, n_t=n_t)


def _zone_tables(B, modes, spec, grid, sh, z, has_res):
    """(tab, tab1, ctab, ur_res) rows of one ring flank with the zone attachment on the grid
    of pitch-point housing angles (see the module docstring): the weighted least-squares fit
    a0 + a1 s of the modal approach over the path, the residual compliance of the spread
    load and the neutral-axis radial deflection per unit residual coordinate at the pitch
    point's angle."""
    R = float(modes.radius)
    w, s = z["w"], z["s"]
    n_g1, m = sh.shape[0], sh.shape[1]
    A0 = np.zeros((n_g1 - 1, m))
    A1 = np.zeros_like(A0)
    for q in range(len(s)):  # one sample of the path at a time: the tables stay small
        sq = np.asarray(B.shapes_at(modes, grid[:-1] + z["dth"][q]))
        a = z["n_r"][q] * sq[:, :, 0] + z["n_t"][q] * (sq[:, :, 1] - (R - z["r"][q]) * sq[:, :, 2])
        A0 += w[q] * a
        A1 += (w[q] * s[q]) * a
    S1, S2 = float(w @ s), float(w @ s ** 2)
    det = S2 - S1 ** 2  # the weights sum to 1
    a0 = (S2 * A0 - S1 * A1) / det
    a1 = (A1 - S1 * A0) / det
    per = lambda t: np.concatenate([t, t[:1]], 0)  # noqa: E731 - periodic: last node = first
    if not has_res:
        return per(a0), per(a1), None, None
    c_full, ur_full = B.zone_static(spec, grid[:-1], z["dth"], z["n_r"], z["n_t"], z["r"], w)
    om2 = np.asarray(modes.omega, float) ** 2
    abar = A0  # the weighted mean of the modal approach = a0 + a1 s_bar
    c = c_full - (abar ** 2 / om2).sum(1)
    c = np.maximum(c, 1e-6 * c.max())  # positive by Rayleigh-Ritz; the floor guards rounding
    ur = (ur_full - (sh[:-1, :, 0] * abar / om2).sum(1)) / c
    return per(a0), per(a1), per(c), per(ur)


def build_ring_flex(cfg: StageConfig, stage, flanks, fl_G: np.ndarray, n0: int) -> RingFlex:
    """Reduce the rim and tabulate the ring flanks' attachment (see the module docstring)."""
    B = rim_backend()
    spec, r_s = rim_spec(cfg, stage)
    modes = reduced_rim(spec)
    m = len(modes.omega)
    R = float(modes.radius)
    rg = cfg.ring
    n_g = GRID_PER_ELEMENT * rg.elements
    grid = 2.0 * pi * np.arange(n_g + 1) / n_g
    sh = np.asarray(B.shapes_at(modes, grid[:-1]))  # (n_g, m, 3)
    sh = np.concatenate([sh, sh[:1]], 0)  # periodic: the last node is the first
    ring_f = np.flatnonzero(np.asarray(flanks.body_a) == RING)
    theta = np.zeros(len(ring_f))
    tab = np.zeros((len(ring_f), n_g + 1, m))
    has_res = getattr(modes, "residual", None) is not None and hasattr(B, "residual_at")
    ctab = np.zeros((len(ring_f) if has_res else 0, n_g + 1))
    ur_res = np.zeros_like(ctab)
    tab1 = np.zeros_like(tab)
    s_c = np.zeros(len(ring_f))
    # constant-stiffness meshes keep their cells fixed at the pitch point (s = kappa z): there
    # the pitch-point attachment is the exact one
    zone = rg.attachment == "zone" and bool(np.all(np.asarray(flanks.time_varying)[ring_f]))
    if zone and not hasattr(B, "zone_static"):
        raise ConfigError("ring.attachment = 'zone' (rule: needs the rim model's zone_static; "
                          "use attachment = 'pitch_point')")
    for r, f in enumerate(ring_f):
        P = np.asarray(flanks.pitch_point[f], float)
        n = np.asarray(flanks.normal[f], float)
        r_c = float(np.hypot(P[0], P[1]))
        th = float(np.arctan2(P[1], P[0]))
        e_r = np.array([np.cos(th), np.sin(th)])
        e_t = np.array([-np.sin(th), np.cos(th)])
        n_r, n_t = float(n[:2] @ e_r), float(n[:2] @ e_t)
        # the rigid ring's in-plane columns are the rim's n = 0, 1 motion at this point
        if not np.allclose(fl_G[f, [0, 1, 5], 1:], 0.0, atol=1e-12):
            raise AssertionError("ring flank with in-plane s/z structure terms")
        theta[r] = th
        if zone:
            z = flank_zone(flanks, f)
            key = tuple(np.round(np.concatenate([z[k] for k in ("s", "w", "dth", "n_r", "n_t",
                                                                 "r")]), 12))
            key = (id(B), spec, has_res, key)
            if key not in _ZONE_CACHE:
                if len(_ZONE_CACHE) >= 8:
                    _ZONE_CACHE.pop(next(iter(_ZONE_CACHE)))
                _ZONE_CACHE[key] = _zone_tables(B, modes, spec, grid, sh, z, has_res)
            tab[r], tab1[r], c, ur = _ZONE_CACHE[key]
            s_c[r] = float(z["w"] @ z["s"])
            if has_res:
                ctab[r] = c
                ur_res[r] = ur
            continue
        tab[r] = n_r * sh[:, :, 0] + n_t * (sh[:, :, 1] - (R - r_c) * sh[:, :, 2])
        if has_res:
            a = np.array([n_r, n_t])
            G = np.asarray(B.residual_at(modes, grid[:-1], r_c))  # (n_g, 2, 2) at r_c
            G = np.concatenate([G, G[:1]], 0)
            c = np.einsum("a,pab,b->p", a, G, a)
            # the residual compliance is positive (what the modes miss of a point load's
            # static deflection); a floor keeps 1 / c finite where rounding leaves ~0
            ctab[r] = np.maximum(c, 1e-6 * c.max())
            # u_r at the neutral axis per unit w: the residual displacement is -F G a (force
            # -F n on the rim), w = -F c, so u_r / w = (G a)_r / c; G's radial row at the
            # neutral axis equals its row at r_c (the offset acts on u_t only)
            ur_res[r] = (G @ a)[:, 0] / ctab[r]
    if rg.n_supports > 0:
        k_ax = rg.n_supports * rg.support_k_axial
        k_tilt = 0.5 * rg.n_supports * rg.support_k_axial * r_s ** 2
    else:
        k_ax = 2.0 * pi * r_s * rg.foundation_k_axial
        k_tilt = pi * r_s ** 3 * rg.foundation_k_axial
    sa = np.asarray(modes.support_angles, float)
    sf = np.asarray(modes.support_force, float)
    if rg.n_supports > 0:
        c, s_ = np.cos(sa)[:, None], np.sin(sa)[:, None]
        react = np.stack([(c * sf[:, 0] - s_ * sf[:, 1]).sum(0),
                          (s_ * sf[:, 0] + c * sf[:, 1]).sum(0),
                          (r_s * sf[:, 1]).sum(0)])
    else:  # the foundation's line loads -k u at R_s, integrated over the circumference
        th = grid[:-1, None]
        fr = -rg.foundation_k_radial * sh[:-1, :, 0]
        ft = -rg.foundation_k_tangential * (sh[:-1, :, 1] - (R - r_s) * sh[:-1, :, 2])
        dl = 2.0 * pi * r_s / n_g
        react = np.stack([((np.cos(th) * fr - np.sin(th) * ft) * dl).sum(0),
                          ((np.sin(th) * fr + np.cos(th) * ft) * dl).sum(0),
                          (r_s * ft * dl).sum(0)])
    return RingFlex(spec=spec, modes=modes, n0=n0, react=react, omega=np.asarray(modes.omega, float),
                    zeta=rg.modal_damping_ratio, flanks=ring_f.astype(np.int64), theta=theta,
                    tab=np.ascontiguousarray(tab), tab1=np.ascontiguousarray(tab1), s_centroid=s_c,
                    ctab=np.ascontiguousarray(ctab),
                    ur_res=np.ascontiguousarray(ur_res),
                    ur_tab=np.ascontiguousarray(sh[:, :, 0]),
                    support_angles=np.asarray(modes.support_angles, float),
                    support_force=np.asarray(modes.support_force, float),
                    support_radius=float(r_s), k_axial=float(k_ax), k_tilt=float(k_tilt))


def condensed_ring_supports(cfg: StageConfig, r_s: float) -> np.ndarray:
    """The rigid ring's equivalent supports of the rim's (issue 15): k_xy = n_s (k_r + k_t)/2,
    k_z = n_s k_a, k_tilt = n_s k_a R_s^2 / 2, k_thz = n_s k_t R_s^2 (foundation: the same
    integrals over the circumference) [N/m, N m/rad]."""
    rg = cfg.ring
    if rg.n_supports > 0:
        ns = rg.n_supports
        kr, kt, ka = rg.support_k_radial, rg.support_k_tangential, rg.support_k_axial
    else:  # per m of circumference: sum over supports -> integral 2 pi R_s
        ns = 2.0 * pi * r_s
        kr, kt, ka = rg.foundation_k_radial, rg.foundation_k_tangential, rg.foundation_k_axial
    return np.array([0.5 * ns * (kr + kt), 0.5 * ns * (kr + kt), ns * ka,
                     0.5 * ns * ka * r_s ** 2, 0.5 * ns * ka * r_s ** 2, ns * kt * r_s ** 2])


def attach(rf: RingFlex, phi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """((F_r, m) attachment coefficients of the flanks' constant terms, (n_res,) residual
    stiffnesses [N/m], (F_r, m) coefficients of their slopes along s [1/m]) at carrier angle
    phi (the kernel's interpolation, kernel.rim.rim_attach)."""
    n_g = rf.tab.shape[1] - 1
    out = np.zeros((len(rf.flanks), rf.n_modes))
    out1 = np.zeros_like(out)
    kres = np.zeros(rf.n_res)
    for r in range(len(rf.flanks)):
        u = ((phi + rf.theta[r]) / (2 * pi) % 1.0) * n_g
        i = min(int(u), n_g - 1)
        c = u - i
        out[r] = rf.tab[r, i] + c * (rf.tab[r, i + 1] - rf.tab[r, i])
        out1[r] = rf.tab1[r, i] + c * (rf.tab1[r, i + 1] - rf.tab1[r, i])
        if r < rf.n_res:
            kres[r] = 1.0 / (rf.ctab[r, i] + c * (rf.ctab[r, i + 1] - rf.ctab[r, i]))
    return out, kres, out1


def extend_model(model, cfg: StageConfig):
    """The lumped model with the rim's modal coordinates appended (see the module docstring):
    M, K, C padded with the diagonal modal block, the ring flanks' in-plane ring-body columns
    removed, the ring body on the condensed supports."""
    n0 = model.n_dof
    rf = build_ring_flex(cfg, model.stage, model.flanks, model.fl_G, n0)
    m = rf.n_modes
    nd = n0 + rf.n_coords
    ring_f = rf.flanks
    fl_G = model.fl_G.copy()
    fl_G[ring_f[:, None], [0, 1, 5]] = 0.0  # in-plane ring motion is the rim's

    def pad(A):
        out = np.zeros((nd, nd))
        out[:n0, :n0] = A
        return out

    M, K, C = pad(model.M), pad(model.K), pad(model.C)
    idx = np.arange(n0, n0 + m)  # modal; the residual coordinates: massless, K in the kernel
    M[idx, idx] = 1.0
    K[idx, idx] = rf.omega ** 2
    C[idx, idx] = 2.0 * rf.zeta * rf.omega
    # ring body: condensed supports on the inert in-plane coordinates, the rim's axial support
    o = 6 * RING
    k_old = np.asarray(model.supports["ring"], float)
    c_old = np.asarray(model.support_damping["ring"], float)
    k_new = condensed_ring_supports(cfg, rf.support_radius)
    k_new[2], k_new[3], k_new[4] = rf.k_axial, rf.k_tilt, rf.k_tilt
    # damping of the ring body's supports: the configured ratio c/k of the rigid ring's
    ratio = np.divide(c_old, k_old, out=np.zeros(6), where=k_old > 0)
    c_new = ratio * k_new
    for i in range(6):
        K[o + i, o + i] += k_new[i] - k_old[i]
        C[o + i, o + i] += c_new[i] - c_old[i]
    sup = dict(model.supports)
    sup["ring"] = k_new
    sup_c = dict(model.support_damping)
    sup_c["ring"] = c_new
    Bms = np.zeros(model.planet_bearing_maps.shape[:2] + (nd,))
    Bms[:, :, :n0] = model.planet_bearing_maps
    wu = None
    if model.windup_map is not None:
        wu = np.zeros(nd)
        wu[:n0] = model.windup_map
    names = model.dof_names + tuple(f"rim.q{i + 1}" for i in range(m)) + \
        tuple(f"rim.w{r + 1}" for r in range(rf.n_res))
    return replace(model, n_dof=nd, dof_names=names, M=M, K=K, C=C, fl_G=fl_G, supports=sup,
                   support_damping=sup_c, planet_bearing_maps=Bms, windup_map=wu, rim=rf)
