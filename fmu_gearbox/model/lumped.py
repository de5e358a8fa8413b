"""Layer 3 — lumped model: bodies, supports, flanges and meshes -> matrices and maps.

Coordinates (SPEC §3, docs/model.md). Bodies in the order sun, ring, carrier, planet 1..N,
six coordinates each: translations x, y, z and rotations thx, thy, thz. Sun, ring and carrier
coordinates are components in the carrier-fixed frame; planet coordinates in the planet's
carrier-fixed frame (radial, tangential, axial). Elastic rotations are measured from the
rigid-body kinematics, except the carrier's thz slot, which holds the *total* carrier angle
``phi_c``: the mechanism's one rigid-body coordinate (seed 004 eq. 12, X_R). With the ring
fixed, the sun's total angle is ``(1 + z_r/z_s) phi_c + thz_s``, the planet's
``(1 - z_r/z_p) phi_c + thz_p``, the ring's ``thz_r``. Torque-driven flanges add one angle each
(the external inertia); speed-driven flanges add a prescribed angle (no coordinate).

The mass matrix couples phi_c with the elastic coordinates (seed 004 eq. 16–19: the rigid
acceleration loads the bodies through M_fR); the rotating-frame terms (Coriolis, centripetal,
Euler, gyroscopic, centrifugal) depend on phi_c' and are evaluated in the kernel.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import cos, pi, sin

import numpy as np

from ..config import Flange, StageConfig
from ..errors import ConfigError
from ..gears.geometry import StageGeometry, stage_geometry
from .errors import ModelErrors, model_errors
from .mass_properties import MassProps, apply_override, stage_masses
from .mesh_cells import FlankSet, build_flanks, build_flanks_lumped, structure_vectors

SUN, RING, CARRIER = 0, 1, 2
DOF_NAMES = ("x", "y", "z", "thx", "thy", "thz")
PLANET_DOF_NAMES = ("r", "t", "z", "thr", "tht", "thz")


@dataclass(frozen=True)
class Kinematics:
    """Rigid-body speed ratios relative to the carrier (ring fixed)."""

    ratio: float  # sun / carrier = 1 + z_r/z_s
    planet_spin: float  # planet absolute / carrier = 1 - z_r/z_p
    planet_rel: float  # planet relative to carrier / carrier = -z_r/z_p
    mesh_teeth: float  # mesh cycles per carrier revolution = z_r


@dataclass(frozen=True)
class LumpedModel:
    """Matrices and maps of the linear part of the model plus the flank (contact) data."""

    n_planets: int
    n_dof: int
    dof_names: tuple[str, ...]
    i_phi: int  # index of the carrier angle phi_c
    i_sun_thz: int
    flange_dofs: dict[str, int]  # torque-driven flange -> its angle coordinate
    M: np.ndarray
    K: np.ndarray  # bearings, supports, shafts (no meshes)
    C: np.ndarray  # their damping
    flanks: FlankSet
    fl_dofs: np.ndarray  # (F, 12) coordinates touched by each flank
    fl_G: np.ndarray  # (F, 12, 3) structure vectors in coordinate components
    mesh_eta: np.ndarray  # (F,) cell damping / stiffness [s]
    kin: Kinematics
    masses: dict[str, MassProps]
    planet_angles: tuple[float, ...]
    carrier_radius: float
    supports: dict[str, np.ndarray]  # per body type (the planets' default under "planet")
    support_damping: dict[str, np.ndarray]
    planet_bearings: np.ndarray  # (N, 6) bearing stiffness of each planet (overrides applied)
    planet_bearing_damping: np.ndarray  # (N, 6)
    # (N, 6, n_dof): q -> bearing deflection of each planet (planet minus pin; with carrier
    # wind-up the pin follows the condensed plate rotation, carrier_windup)
    planet_bearing_maps: np.ndarray
    windup_map: np.ndarray | None  # (n_dof,) q -> relative plate rotation [rad], or None
    carrier_flange: Flange
    sun_flange: Flange
    shaft_damping: dict[str, float]  # N m s/rad per flange
    # body arrays for the rotating-frame terms
    b_off: np.ndarray
    b_m: np.ndarray
    b_jd: np.ndarray
    b_jp: np.ndarray
    b_k: np.ndarray
    b_rad: np.ndarray
    b_cxy: np.ndarray
    b_ctilt: np.ndarray
    b_rot_c: np.ndarray
    b_rot_s: np.ndarray
    gravity: np.ndarray
    stage: StageGeometry | None = None
    config: StageConfig | None = field(default=None, repr=False)
    electrical_damping: float = 0.0  # N m s/rad on the generator inertia (see assembly)
    errors: ModelErrors | None = field(default=None, repr=False)  # model.errors; None = ideal
    # the fractional mesh element (model/fractional.py); None: the viscous mesh damping
    mesh_frac: object | None = field(default=None, repr=False)
    # the flexible ring (model/ring_flex.py): its modal coordinates are the last n_modes; None:
    # the rigid ring
    rim: object | None = field(default=None, repr=False)


    def dof(self, body: str, name: str) -> int:
        """Index of coordinate ``name`` of body 'sun', 'ring', 'carrier' or 'p<j>' (1-based)."""
        return self.dof_names.index(f"{body}.{name}")


def body_offset(b: int) -> int:
    return 6 * b


def _support_matrix(k6) -> np.ndarray:
    return np.diag(np.asarray(k6, float))


def assemble_model(cfg: StageConfig, mesh_eta: float | np.ndarray = 0.0,
                   support_eta: dict | None = None, shaft_eta: dict | None = None) -> LumpedModel:
    """Assemble the lumped model of a configuration.

    Damping: element damping proportional to element stiffness with the given coefficients
    eta [s] (``mesh_eta`` per flank, ``support_eta`` per body, ``shaft_eta`` per flange); the
    defaults (0) give the undamped model. The coefficients that give the requested modal damping
    ratio are fitted above this layer (:func:`fmu_gearbox.analysis.damping.build_model`).
    """
    if support_eta is None:
        support_eta = {b: np.zeros(6) for b in ("sun", "ring", "carrier", "planet")}
    if shaft_eta is None:
        shaft_eta = {"carrier": 0.0, "sun": 0.0}
    n = cfg.n_planets
    if cfg.gear is not None:
        stage = stage_geometry(cfg.gear)
        flanks = build_flanks(stage, cfg.mesh, cfg.material)
        derived = stage_masses(stage, cfg.material.density)
        angles = stage.planet_angles
        a_w = stage.sp.center_distance
        zs, zp, zr = cfg.gear.z_sun, cfg.gear.z_planet, cfg.gear.z_ring
        kin = Kinematics(1 + zr / zs, 1 - zr / zp, -zr / zp, float(zr))
    else:
        ld = cfg.lumped
        stage = None
        flanks = build_flanks_lumped(ld, cfg.mesh)
        derived = {}
        angles = ld.planet_angles or tuple(2 * pi * j / n for j in range(n))
        a_w = ld.carrier_radius
        rr_s = ld.base_radius_ring / ld.base_radius_sun
        rr_p = ld.base_radius_ring / ld.base_radius_planet
        kin = Kinematics(1 + rr_s, 1 - rr_p, -rr_p, float(ld.z_ring or 0))
    masses = {b: apply_override(derived.get(b), cfg.bodies.get(b), b)
              for b in ("sun", "ring", "carrier", "planet")}

    names = []
    for b, nm in ((SUN, "sun"), (RING, "ring"), (CARRIER, "carrier")):
        names += [f"{nm}.{d}" for d in DOF_NAMES]
    for j in range(n):
        names += [f"p{j + 1}.{d}" for d in PLANET_DOF_NAMES]
    names[6 * CARRIER + 5] = "carrier.phi"
    flange_dofs = {}
    for key, fl in (("carrier", cfg.carrier_flange), ("sun", cfg.sun_flange)):
        if fl.mode == "torque":
            flange_dofs[key] = len(names)
            names.append(f"{key}_flange.phi")
    nd = len(names)
    i_phi = 6 * CARRIER + 5
    i_sun = 6 * SUN + 5

    # --- mass matrix -------------------------------------------------------------------
    M = np.zeros((nd, nd))
    bodies = [("sun", SUN, kin.ratio, 0.0), ("ring", RING, 0.0, 0.0),
              ("carrier", CARRIER, 1.0, 0.0)]
    bodies += [("planet", 3 + j, kin.planet_spin, a_w) for j in range(n)]
    for nm, b, k_spin, rad in bodies:
        mp = masses[nm]
        o = body_offset(b)
        M[o, o] = M[o + 1, o + 1] = M[o + 2, o + 2] = mp.mass
        M[o + 3, o + 3] = M[o + 4, o + 4] = mp.j_diam
        if b == CARRIER:
            M[i_phi, i_phi] += mp.j_polar
            continue
        M[o + 5, o + 5] += mp.j_polar
        # kinetic coupling with the rigid rotation: 1/2 J (k phi' + thz')^2, 1/2 m (R phi' + u_t')^2
        M[o + 5, i_phi] += mp.j_polar * k_spin
        M[i_phi, o + 5] += mp.j_polar * k_spin
        M[i_phi, i_phi] += mp.j_polar * k_spin ** 2
        if rad > 0.0:
            M[o + 1, i_phi] += mp.mass * rad
            M[i_phi, o + 1] += mp.mass * rad
            M[i_phi, i_phi] += mp.mass * rad ** 2
    for key, fl in (("carrier", cfg.carrier_flange), ("sun", cfg.sun_flange)):
        if key in flange_dofs:
            M[flange_dofs[key], flange_dofs[key]] = fl.external_inertia

    # --- supports, planet bearings, shafts -----------------------------------------------
    K = np.zeros((nd, nd))
    C = np.zeros((nd, nd))
    sup = {b: np.asarray(cfg.supports[b], float) for b in ("sun", "ring", "carrier", "planet")}
    if cfg.support_damping:
        sup_c = {b: np.asarray(cfg.support_damping.get(b, np.zeros(6)), float) for b in sup}
    else:
        sup_c = {b: np.asarray(support_eta[b], float) * sup[b] for b in sup}
    for nm, b in (("sun", SUN), ("ring", RING), ("carrier", CARRIER)):
        o = body_offset(b)
        idx = np.arange(o, o + 6)
        keep = idx != i_phi  # the carrier's rotation is the rigid coordinate
        ks, cs = sup[nm], sup_c[nm]
        for i, d in enumerate(idx):
            if keep[i]:
                K[d, d] += ks[i]
                C[d, d] += cs[i]
    e_z = np.array([0.0, 0.0, 1.0])
    kp = np.array([cfg.supports.get(f"planet_{j + 1}", sup["planet"]) for j in range(n)], float)
    if cfg.support_damping:
        cp = np.array([cfg.support_damping.get(f"planet_{j + 1}", sup_c["planet"])
                       for j in range(n)], float)
    else:
        cp = np.asarray(support_eta["planet"], float) * kp
    Bms = np.array([planet_bearing_map(nd, j, psi, a_w) for j, psi in enumerate(angles)])
    windup = None
    if cfg.mesh.carrier_windup_stiffness > 0.0:
        windup = carrier_windup(Bms, kp, cfg.mesh.carrier_windup_stiffness, a_w,
                                _plate_spacing(cfg), cfg.mesh.carrier_windup_side)
        Bms = windup[0]
        K += cfg.mesh.carrier_windup_stiffness * np.outer(windup[1], windup[1])
    for j in range(n):
        Bm = Bms[j]
        K += Bm.T @ np.diag(kp[j]) @ Bm
        C += Bm.T @ np.diag(cp[j]) @ Bm
    shaft_c = {"carrier": 0.0, "sun": 0.0}
    for key, fl in (("carrier", cfg.carrier_flange), ("sun", cfg.sun_flange)):
        if fl.mode == "free":
            continue
        c_sh = fl.shaft_damping if fl.shaft_damping is not None else shaft_eta[key] * fl.shaft_stiffness
        shaft_c[key] = float(c_sh)
        t = shaft_twist_map(nd, key, flange_dofs, kin, i_phi, i_sun)
        K += fl.shaft_stiffness * np.outer(t, t)
        C += c_sh * np.outer(t, t)
    del e_z
    el = cfg.damping.electrical if "sun" in flange_dofs else 0.0
    if el > 0.0:
        # the generator's electrical damping (docs/model.md "Damping"): a damper on the
        # generator inertia's speed relative to the rotor speed referred to it, so that it
        # damps the drivetrain's torsional modes but never the rigid rotation or the mean
        # torque. A torque-driven rotor is its own coordinate; a speed-driven rotor's speed is
        # an input, whose share (el * ratio * w_c on the generator) the solver adds.
        t = np.zeros(nd)
        t[flange_dofs["sun"]] = 1.0
        if "carrier" in flange_dofs:
            t[flange_dofs["carrier"]] -= kin.ratio
        C += el * np.outer(t, t)

    # --- meshes ----------------------------------------------------------------------
    G_carrier = structure_vectors(flanks)  # (F, 12, 3) carrier-frame components
    F = flanks.n_flanks
    fl_dofs = np.zeros((F, 12), dtype=np.int64)
    fl_G = np.zeros((F, 12, 3))
    for f in range(F):
        a = int(flanks.body_a[f])
        j = int(flanks.planet[f])
        pb = 3 + j
        R = _rot(angles[j])
        fl_dofs[f, :6] = np.arange(body_offset(a), body_offset(a) + 6)
        fl_dofs[f, 6:] = np.arange(body_offset(pb), body_offset(pb) + 6)
        fl_G[f, :6] = G_carrier[f, :6]
        # planet coordinates are local: n . u_carrier = (R^T n) . u_local
        fl_G[f, 6:9] = R.T @ G_carrier[f, 6:9]
        fl_G[f, 9:12] = R.T @ G_carrier[f, 9:12]
    eta = np.broadcast_to(np.asarray(mesh_eta, float), (F,)).copy()

    # --- body arrays for the kernel ---------------------------------------------------
    nb = 3 + n
    b_off = np.array([body_offset(b) for b in range(nb)], dtype=np.int64)
    b_m = np.array([masses[nm].mass for nm, *_ in bodies])
    b_jd = np.array([masses[nm].j_diam for nm, *_ in bodies])
    b_jp = np.array([masses[nm].j_polar for nm, *_ in bodies])
    b_k = np.array([k for _, _, k, _ in bodies])
    b_rad = np.array([r for *_, r in bodies])
    # housing-fixed supports damp absolute velocities (circulatory term in the rotating frame)
    b_cxy = np.array([sup_c[nm][0] if b < 3 else 0.0 for nm, b, *_ in bodies])
    b_ctilt = np.array([sup_c[nm][3] if b < 3 else 0.0 for nm, b, *_ in bodies])
    rot = [0.0, 0.0, 0.0] + list(angles)
    b_rot_c = np.cos(rot)
    b_rot_s = np.sin(rot)
    grav = np.zeros(3) if cfg.gravity is None else np.asarray(cfg.gravity, float)

    model = LumpedModel(
        n_planets=n, n_dof=nd, dof_names=tuple(names), i_phi=i_phi, i_sun_thz=i_sun,
        flange_dofs=flange_dofs, M=M, K=K, C=C, flanks=flanks, fl_dofs=fl_dofs, fl_G=fl_G,
        mesh_eta=eta, kin=kin, masses=masses, planet_angles=tuple(angles), carrier_radius=a_w,
        supports=sup, support_damping=sup_c, planet_bearings=kp, planet_bearing_damping=cp,
        planet_bearing_maps=Bms, windup_map=None if windup is None else windup[1],
        carrier_flange=cfg.carrier_flange,
        sun_flange=cfg.sun_flange, shaft_damping=shaft_c, b_off=b_off, b_m=b_m, b_jd=b_jd, b_jp=b_jp, b_k=b_k,
        b_rad=b_rad, b_cxy=b_cxy, b_ctilt=b_ctilt, b_rot_c=b_rot_c, b_rot_s=b_rot_s,
        gravity=grav, stage=stage, config=cfg, electrical_damping=float(el),
        errors=model_errors(cfg, stage, flanks, fl_G, kin, angles))
    if cfg.ring.flexible:
        from .ring_flex import extend_model
        model = extend_model(model, cfg)
    return model


def _rot(psi: float) -> np.ndarray:
    c, s = cos(psi), sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def planet_bearing_map(nd: int, j: int, psi: float, a_w: float) -> np.ndarray:
    """6 x nd map q -> bearing deflection of planet j (planet-local r, t, z, thr, tht, thz).

    Planet displacement minus the carrier pin's: the pin sits at R e_r on the carrier, so
    carrier tilts move it axially; the carrier's own rotation is the frame itself.
    """
    B = np.zeros((6, nd))
    po = body_offset(3 + j)
    co = body_offset(CARRIER)
    R = _rot(psi)
    B[:, po:po + 6] = np.eye(6)
    r_pin = a_w * np.array([cos(psi), sin(psi), 0.0])
    # carrier translation and tilt at the pin, carrier-frame components: u_c + th_c x r_pin
    T = np.zeros((3, 6))
    T[:, :3] = np.eye(3)
    T[:, 3:] = -_skew(r_pin)  # th x r = -r x th
    T[:, 5] = 0.0  # carrier thz is the frame rotation
    B[0:3, co:co + 6] -= R.T @ T
    Rt = np.zeros((3, 6))
    Rt[:, 3:5] = np.eye(3)[:, :2]
    B[3:6, co:co + 6] -= R.T @ Rt
    return B


def _plate_spacing(cfg: StageConfig) -> float:
    """Carrier plate spacing [m]: as configured, else the planet face width."""
    L = cfg.mesh.carrier_plate_spacing
    if L <= 0.0:
        L = cfg.gear.face_width_planet if cfg.gear is not None else cfg.lumped.face_width
    if not L > 0.0:
        raise ConfigError("mesh.carrier_windup_stiffness > 0 needs mesh.carrier_plate_spacing "
                          "or a face width (rule: positive plate spacing in m)")
    return float(L)


def carrier_windup(B: np.ndarray, kb: np.ndarray, k_wu: float, a_w: float, spacing: float,
                   side: int) -> tuple[np.ndarray, np.ndarray]:
    """Carrier wind-up condensed into the planet bearings (docs/model.md §3a).

    The carrier body is the plate on side ``side`` (-1: z-, +1: z+), which takes the torque;
    the other plate, ``spacing`` [m] away, turns by dtheta relative to it against the web
    stiffness ``k_wu`` [N m/rad]. A rigid pin between the plates at radius a_w then moves
    tangentially by a_w dtheta (1/2 - side z / L): at the planet's mid-plane a_w dtheta / 2 and
    a tilt about the radial axis side a_w dtheta / L (u_t = -theta_r z). dtheta is massless:
    minimising 1/2 k_wu dtheta^2 + sum_j 1/2 (B_j q - a dtheta)^T K_j (B_j q - a dtheta) gives
    dtheta = t q with t = sum_j a^T K_j B_j / (k_wu + sum_j a^T K_j a), so the bearing
    deflections become B'_j = B_j - a t and the stiffness sum_j B'_j^T K_j B'_j + k_wu t^T t.
    Returns (B' (N, 6, n_dof), t (n_dof,)).
    """
    a = np.array([0.0, 0.5 * a_w, 0.0, side * a_w / spacing, 0.0, 0.0])
    h = sum((a * kb[j]) @ B[j] for j in range(B.shape[0]))
    d = k_wu + sum(float((a * kb[j]) @ a) for j in range(B.shape[0]))
    t = h / d
    return B - a[None, :, None] * t[None, None, :], t


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def shaft_twist_map(nd: int, key: str, flange_dofs: dict, kin: Kinematics, i_phi: int,
                    i_sun: int) -> np.ndarray:
    """Row vector t with twist = flange angle - body angle = t . q (+ prescribed angle).

    For a speed-driven flange the prescribed angle enters the right-hand side (see the
    kernel's fext_k); here only the body side (and a torque flange's own angle) appear.
    """
    t = np.zeros(nd)
    if key in flange_dofs:
        t[flange_dofs[key]] = 1.0
    if key == "carrier":
        t[i_phi] -= 1.0
    else:
        t[i_phi] -= kin.ratio
        t[i_sun] -= 1.0
    return t


def rigid_mode(model: LumpedModel) -> np.ndarray:
    """The mechanism's rigid rotation: phi_c = 1, flange angles following, elastic zero."""
    r = np.zeros(model.n_dof)
    r[model.i_phi] = 1.0
    if "carrier" in model.flange_dofs:
        r[model.flange_dofs["carrier"]] = 1.0
    if "sun" in model.flange_dofs:
        r[model.flange_dofs["sun"]] = model.kin.ratio
    return r


def mean_flank_matrices(model: LumpedModel) -> dict[int, np.ndarray]:
    """Cycle-mean stiffness matrix [nd x nd] of every drive flank (all cells loaded)."""
    from .mesh_cells import mean_flank_moments
    fl = model.flanks
    S = mean_flank_moments(fl)
    out = {}
    rim_rows = {}
    if model.rim is not None:  # ring flanks on the rim, attached at carrier angle 0
        from .ring_flex import attach
        Gm, _, Gm1 = attach(model.rim, 0.0)
        rim_rows = {int(f): r for r, f in enumerate(model.rim.flanks)}
    for f in np.flatnonzero(~fl.back):
        Kf = np.zeros((model.n_dof, model.n_dof))
        d = model.fl_dofs[f]
        if int(f) in rim_rows:
            g = np.zeros((model.n_dof, 3))
            g[d] = model.fl_G[f]
            rf, r = model.rim, rim_rows[int(f)]
            g[rf.n0:rf.n0 + rf.n_modes, 0] = Gm[r]
            g[rf.n0:rf.n0 + rf.n_modes, 1] = Gm1[r]  # zone attachment: the slope along s
            if r < rf.n_res:  # its residual coordinate
                g[rf.n0 + rf.n_modes + r, 0] = 1.0
            Kf = g @ S[f] @ g.T
        else:
            Kf[np.ix_(d, d)] = model.fl_G[f] @ S[f] @ model.fl_G[f].T
        out[int(f)] = Kf
    return out


def mean_mesh_tangent(model: LumpedModel) -> np.ndarray:
    """Cycle-mean stiffness matrix of all drive flanks [nd x nd]."""
    return sum(mean_flank_matrices(model).values())
