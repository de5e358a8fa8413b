"""Layer 4 — solver: quasi-static initial equilibrium, implicit time stepping, outputs.

Stepping API (wrapped by the FMU, used directly by tests and the harness)::

    sim = Simulator(model)
    sim.initialize(t0, FlangeInputs(...))      # quasi-static equilibrium at the operating point
    y = sim.advance(t_next, FlangeInputs(...)) # inputs held over [t, t_next] (FMI semantics)
    s = sim.get_state(); ...; sim.set_state(s) # exact copy/restore

Integration: Newmark average acceleration (beta = 1/4, gamma = 1/2, no numerical damping) or
HHT-alpha; internal step ``h`` independent of the caller's step: each call is divided into
equal sub-steps no longer than ``h`` so the last one lands exactly on ``t_next``.

Inputs over a call (``solver.input_hold``): ``"linear"`` (default) ramps from the previous
call's inputs to this call's over the step — continuous inputs, delayed by one communication
step; ``"zero"`` holds them constant (the FMI 2.0 reading of canInterpolateInputs = false),
which turns a sampled ramp into a staircase whose steps excite modes near the communication
frequency (docs/numerics.md gives the numbers). Neither differentiates the samples. Unilateral
contact per cell, iterated to convergence in every step (kernel.newmark_steps).

Flanges (SPEC §3): speed-driven — the flange angle is the integral of the held input speed
(never a differentiated speed), connected to the body by the shaft spring-damper; output the
shaft torque. Torque-driven — the input torque acts on the external inertia, which drives the
body through the shaft; output its speed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import ceil, isfinite, pi
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from .kernel_cache import kernel
from ..config import FLANGE_MODES  # the kernel's flange codes: 0 free, 1 speed, 2 torque
from ..errors import ConfigError, SolverError
from ..model.lumped import LumpedModel, rigid_mode, shaft_twist_map

MESH_FIELDS = ("F_n", "F_t", "F_r", "F_a", "k", "dte", "n_pairs", "K_Hbeta", "w_max")
BEARING_PLANET_FIELDS = ("F_r", "F_t", "F_a", "M_r", "M_t")
BEARING_FIELDS = ("F_x", "F_y", "F_a", "M_x", "M_y")
N_INPUTS = 9  # carrier w, tau, sun w, tau, carrier F_x F_y F_z M_x M_y


@dataclass(frozen=True)
class FlangeInputs:
    """Flange inputs [rad/s, N m]; each flange uses the one its mode needs."""

    carrier_w: float = 0.0
    carrier_tau: float = 0.0
    sun_w: float = 0.0
    sun_tau: float = 0.0
    # the main shaft's non-torque load on the carrier, housing frame [N, N m]; the force acts
    # at loads.axial_position on the gear axis (docs/model.md "Non-torque loads")
    carrier_F_x: float = 0.0
    carrier_F_y: float = 0.0
    carrier_F_z: float = 0.0
    carrier_M_x: float = 0.0
    carrier_M_y: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.carrier_w, self.carrier_tau, self.sun_w, self.sun_tau,
                         self.carrier_F_x, self.carrier_F_y, self.carrier_F_z,
                         self.carrier_M_x, self.carrier_M_y])


@dataclass
class SimState:
    """The complete solver state; ``copy()`` restores the run exactly.

    ``kg_buf`` rows ``kg_idx[0]:kg_idx[1]`` hold carrier angles and running integrals of the
    planets' sun-mesh forces over (a little more than) the last mesh cycle, for the cycle-mean
    K_gamma (kernel.kgamma_update); ``kg_idx[2]`` = 1 once ``kg_last`` holds the last forces.
    ``kh_buf`` (same rows) holds the running integrals of every mesh's slice loads for the
    cycle-mean K_Hbeta (kernel.khbeta_update), ``kh_last`` the last ones.
    """

    t: float
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    phi_f: np.ndarray  # prescribed angles of speed-driven flanges
    fprev: np.ndarray  # HHT: non-inertial residual of the last step
    kg_buf: np.ndarray
    kg_idx: np.ndarray
    kg_last: np.ndarray
    kh_buf: np.ndarray
    kh_last: np.ndarray
    steps: int = 0
    iterations: int = 0
    inputs: np.ndarray = field(default_factory=lambda: np.zeros(N_INPUTS))
    # the fractional mesh elements' force moments (F, N, 3) [N, N m] (kernel/fractional.py);
    # N = 0 with the viscous mesh damping
    fr_p: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))

    def copy(self) -> "SimState":
        return SimState(self.t, self.x.copy(), self.v.copy(), self.a.copy(), self.phi_f.copy(),
                        self.fprev.copy(), self.kg_buf.copy(), self.kg_idx.copy(),
                        self.kg_last.copy(), self.kh_buf.copy(), self.kh_last.copy(), self.steps,
                        self.iterations, self.inputs.copy(), self.fr_p.copy())


# tooth stresses per mesh type (issue 17), after the kernel's outputs: sigma_H, then the root
# stress of gear A (sun or ring), then the planet's (kernel.stress_from_kinematics columns)
STRESS_FIELDS = {"sp": ("sigma_H", "sigma_F_sun", "sigma_F_planet"),
                 "rp": ("sigma_H", "sigma_F_ring", "sigma_F_planet")}


def output_names(n_planets: int) -> tuple[str, ...]:
    """Names of the output vector (FMU variable names): the kernel's, then the stresses."""
    return kernel_output_names(n_planets) + stress_output_names(n_planets)


def stress_output_names(n_planets: int) -> tuple[str, ...]:
    """Names of the tooth-stress outputs [Pa], sp meshes then rp meshes."""
    return tuple(f"mesh.{mt}[{j}].{f}" for mt in ("sp", "rp") for j in range(1, n_planets + 1)
                 for f in STRESS_FIELDS[mt])


def kernel_output_names(n_planets: int) -> tuple[str, ...]:
    """Names of the compiled kernel's output vector."""
    names = ["carrier.w", "carrier.tau", "sun.w", "sun.tau", "ring.tau", "carrier.phi",
             "carrier.w_body", "sun.w_body"]
    for mt in ("sp", "rp"):
        for j in range(1, n_planets + 1):
            names += [f"mesh.{mt}[{j}].{f}" for f in MESH_FIELDS]
    for j in range(1, n_planets + 1):
        names += [f"bearing.p[{j}].{f}" for f in BEARING_PLANET_FIELDS]
    names += [f"bearing.s.{f}" for f in BEARING_FIELDS]
    names += [f"bearing.c.{f}" for f in BEARING_FIELDS]
    names += ["ring.F_x", "ring.F_y", "ring.F_a", "ring.M_x", "ring.M_y"]
    names += [f"kpi.load_share[{j}]" for j in range(1, n_planets + 1)]
    names += ["kpi.K_gamma", "kpi.K_gamma_inst", "power.dissipated"]
    return tuple(names)


class Simulator:
    """Time-domain simulation of a lumped model (one instance per run)."""

    def __init__(self, model: LumpedModel, h: float | None = None, scheme: str | None = None,
                 hht_alpha: float | None = None, max_iter: int | None = None,
                 input_hold: str | None = None):
        cfg = model.config
        self.model = model
        self._z_load = float(cfg.loads.axial_position) if cfg else 0.0
        self._hload = np.zeros(5)
        self.h = float(h if h is not None else (cfg.solver.h if cfg else 1e-4))
        scheme = scheme or (cfg.solver.scheme if cfg else "newmark")
        alpha = hht_alpha if hht_alpha is not None else (cfg.solver.hht_alpha if cfg else 0.0)
        if scheme == "newmark":
            alpha = 0.0
        if not (self.h > 0 and np.isfinite(self.h)):
            raise ConfigError(f"solver.h = {self.h} (rule: positive finite step in s)")
        self.alpha = float(alpha)
        self.beta = (1.0 - self.alpha) ** 2 / 4.0
        self.gamma = 0.5 - self.alpha
        self.max_iter = int(max_iter or (cfg.solver.max_contact_iterations if cfg else 30))
        self.input_hold = input_hold or (cfg.solver.input_hold if cfg else "linear")
        if self.input_hold not in ("zero", "linear"):
            raise ConfigError(f"solver.input_hold = {self.input_hold!r} (rule: 'zero' or 'linear')")
        self.names = output_names(model.n_planets) + rim_output_names(model)
        self._prepare()
        self.state: SimState | None = None

    # ----------------------------------------------------------------------------------
    def _prepare(self) -> None:
        m = self.model
        fl = m.flanks
        n = m.n_dof
        self.n = n
        self.rigid = rigid_mode(m)
        # speed-driven flanges: shaft twist t = phi_f + tq.q ; force (k phi_f + c w) (-tq)
        self.speed_keys = []
        tq_rows, ks, cs = [], [], []
        for key, fl_def in (("carrier", m.carrier_flange), ("sun", m.sun_flange)):
            if fl_def.mode == "speed":
                tq = shaft_twist_map(n, key, m.flange_dofs, m.kin, m.i_phi, m.i_sun_thz)
                self.speed_keys.append(key)
                tq_rows.append(-tq)
                ks.append(fl_def.shaft_stiffness)
                cs.append(m.shaft_damping[key])
        # the generator's electrical damping against a speed-driven rotor: its reference
        # el * ratio * w_c enters like one more speed-driven row (no spring, no angle)
        self.el_row = None
        if m.electrical_damping > 0.0 and m.carrier_flange.mode == "speed":
            e = np.zeros(n)
            e[m.flange_dofs["sun"]] = 1.0
            tq_rows.append(e)
            ks.append(0.0)
            cs.append(m.electrical_damping * m.kin.ratio)
            self.el_row = len(tq_rows) - 1
        self.speed_vec = np.array(tq_rows).reshape(len(tq_rows), n)
        self.fext_k = np.array(ks, float)
        self.fext_c = np.array(cs, float)
        self.torque_keys = [k for k in ("carrier", "sun") if k in m.flange_dofs]
        self.torque_dofs = np.array([m.flange_dofs[k] for k in self.torque_keys], dtype=np.int64)
        self.errors = m.errors if m.errors is not None else model_errors_of(m)
        self.fext_base = pin_preload(m)
        self.pin_e = np.zeros((m.n_planets, 6))
        self.pin_e[:, :2] = self.errors.pin
        U = np.zeros((n, 3 * fl.n_flanks))
        for f in range(fl.n_flanks):
            for c in range(3):
                U[m.fl_dofs[f], 3 * f + c] += m.fl_G[f, :, c]
        self.U = U
        self._rim_prepare()
        self._lhs_cache: dict[float, tuple] = {}
        from scipy.sparse import csr_matrix
        self._csr = []
        for A in (m.M, m.K, m.C):
            c = csr_matrix(A)
            self._csr += [c.indptr.astype(np.int64), c.indices.astype(np.int64),
                          c.data.astype(float)]
        F, nz, npair = fl.n_flanks, fl.n_slices, fl.n_pairs
        # cells (flank, tooth pair, slice): the slice index is the fast one (kernel.flank_cells)
        self.cs = np.zeros((F, npair, nz))
        self.cz = np.zeros((F, npair, nz))
        self.ck = np.zeros((F, npair, nz))
        self.ce = np.zeros((F, npair, nz))
        self.g = np.zeros((F, 3))
        self.gd = np.zeros((F, 3))
        self.fm = np.zeros((F, 3))
        self.S = np.zeros((F, 3, 3))
        self.active = np.zeros(F, dtype=np.int64)
        # largest |s| and |z| a cell of each flank can have (back-flank skip bound)
        w = np.abs(fl.kappa) * fl.dz
        smax = np.maximum(np.abs(fl.s_lo - 0.5 * w), np.abs(fl.s_hi + 0.5 * w))
        smax = np.maximum(smax, np.abs(fl.kappa) * np.abs(fl.z).max(axis=1))
        self.reach = np.ascontiguousarray(np.stack([smax, np.abs(fl.z).max(axis=1)], axis=1))
        scale = np.full(n, 1e-6)
        if self.rim is not None:
            # a modal coordinate's scale: 1e-6 m of the largest approach it gives a flank (the
            # residual coordinates are approaches in m)
            amp = np.abs(self.rim.tab).max(axis=(0, 1))
            n0, m_ = self.rim.n0, self.rim.n_modes
            scale[n0:n0 + m_] = 1e-6 / np.maximum(amp, 1e-300)
        self.dof_scale = scale
        self.tol = 1e-4  # x 1e-6 scale: 0.1 nm, 0.1 nrad (mesh deflections ~1e-5 m)
        # output helpers
        self.fl_er = np.array([[np.cos(m.planet_angles[j]), np.sin(m.planet_angles[j]), 0.0]
                               for j in fl.planet])
        self.fl_et = np.array([[-np.sin(m.planet_angles[j]), np.cos(m.planet_angles[j]), 0.0]
                               for j in fl.planet])
        hand = m.config.gear.sun_hand if (m.config and m.config.gear) else (
            m.config.lumped.sun_hand if m.config else 1)
        self.fl_hand = np.where(fl.mesh == 0, hand, -hand).astype(float)
        self.Bp = np.ascontiguousarray(m.planet_bearing_maps)
        self.kb = np.ascontiguousarray(m.planet_bearings, dtype=float)
        self.cb = np.ascontiguousarray(m.planet_bearing_damping, dtype=float)
        self.sup_off = np.array([0, 6, 12], dtype=np.int64)
        self.sup_k = np.array([m.supports[b] for b in ("sun", "ring", "carrier")], float)
        self.sup_c = np.array([m.support_damping[b] for b in ("sun", "ring", "carrier")], float)
        self.ring_thz = m.dof("ring", "thz")
        self.sh_mode = np.array([FLANGE_MODES[f.mode] for f in (m.carrier_flange, m.sun_flange)],
                                dtype=np.int64)
        self.sh_tq = np.array([shaft_twist_map(n, k, m.flange_dofs, m.kin, m.i_phi, m.i_sun_thz)
                               for k in ("carrier", "sun")])
        self.sh_k = np.array([f.shaft_stiffness if f.mode != "free" else 0.0
                              for f in (m.carrier_flange, m.sun_flange)])
        self.sh_c = np.array([m.shaft_damping[k] for k in ("carrier", "sun")], float)
        self.sh_q = np.array([self.speed_keys.index(k) if k in self.speed_keys else -1
                              for k in ("carrier", "sun")], dtype=np.int64)
        self.sh_dof = np.array([m.flange_dofs.get(k, -1) for k in ("carrier", "sun")],
                               dtype=np.int64)
        self._kg_window = 2 * pi / m.kin.mesh_teeth if m.kin.mesh_teeth > 0 else np.inf
        self._nk = len(kernel_output_names(m.n_planets))
        assert len(MESH_FIELDS) == 9 and self.names[self._nk - 3] == "kpi.K_gamma"  # kernel
        assert self.names[self._nk - 3 - m.n_planets] == "kpi.load_share[1]"
        self._stress_prepare()
        # inputs u = [carrier w, carrier tau, sun w, sun tau]: which feed the flanges
        src = {"carrier": (0, 1), "sun": (2, 3)}
        self.speed_src = np.array([src[k][0] for k in self.speed_keys] +
                                  ([0] if self.el_row is not None else []), dtype=np.int64)
        self.torque_src = np.array([src[k][1] for k in self.torque_keys], dtype=np.int64)
        self._pack()

    def _pack(self) -> None:
        """The model's constant arrays in the kernel's packed form (kernel.REAL_FIELDS)."""
        m = self.model
        fl = m.flanks
        er = self.errors
        fr = m.mesh_frac
        Mi, Mj, Mv, Ki, Kj, Kv, Ci, Cj, Cv = self._csr
        real = dict(
            K=m.K, C=m.C, Mv=Mv, Kv=Kv, Cv=Cv, fext_base=self.fext_base,
            fext_k=self.fext_k, fext_c=self.fext_c, speed_vec=self.speed_vec, fl_G=m.fl_G,
            fl_s0=fl.s0, fl_sigma=fl.sigma, fl_slo=fl.s_lo, fl_shi=fl.s_hi, fl_kappa=fl.kappa,
            fl_z=fl.z, fl_dz=fl.dz, fl_len=fl.len_factor, fl_kc=fl.k_const,
            fl_tab_s0=fl.tab_s0, fl_tab_ds=fl.tab_ds, fl_tab_k=fl.tab_k, fl_tab_e=fl.tab_e,
            gap=fl.gap, eta=m.mesh_eta, reach=self.reach, b_m=m.b_m, b_jd=m.b_jd, b_jp=m.b_jp,
            b_k=m.b_k, b_rad=m.b_rad, b_cxy=m.b_cxy, b_ctilt=m.b_ctilt, b_rot_c=m.b_rot_c,
            b_rot_s=m.b_rot_s, gravity=m.gravity, dof_scale=self.dof_scale,
            fl_normal=fl.normal, fl_er=self.fl_er, fl_et=self.fl_et, fl_hand=self.fl_hand,
            sh_tq=self.sh_tq, sh_k=self.sh_k, sh_c=self.sh_c, Bp=self.Bp, kb=self.kb,
            cb=self.cb, sup_k=self.sup_k, sup_c=self.sup_c, fl_lead=fl.lead_e,
            pin_e=self.pin_e, ro_rates=er.runout_rates, ro_coef=er.runout_coef,
            pitch_a=er.pitch_a, pitch_p=er.pitch_p, clr=er.clearance,
            scalars=[fl.p_bt, fl.advance, self.alpha, self.beta, self.gamma, self.tol,
                     fl.beta_b, m.kin.ratio, self._kg_window],
            st_tab_h=self._st_args[0], st_tab_fa=self._st_args[1], st_tab_fb=self._st_args[2],
            st_nf=self._st_args[3],
            fr_rates=fr.rates if fr else np.zeros(0), fr_weights=fr.weights if fr else np.zeros(0),
            fr_mu=fr.mu if fr else np.zeros(0))
        ints = dict(
            Mi=Mi, Mj=Mj, Ki=Ki, Kj=Kj, Ci=Ci, Cj=Cj, torque_dofs=self.torque_dofs,
            fl_dofs=m.fl_dofs, fl_tv=fl.time_varying, fl_back=fl.back, b_off=m.b_off,
            fl_mesh=fl.mesh, fl_planet=fl.planet, sh_mode=self.sh_mode, sh_q=self.sh_q,
            sh_dof=self.sh_dof, sup_off=self.sup_off, speed_src=self.speed_src,
            torque_src=self.torque_src, pitch_idx=er.pitch_idx,
            iscalars=[m.i_phi, self.max_iter, m.i_sun_thz, self.ring_thz,
                      int(er.has_runout), int(er.has_pitch), int(er.has_clearance),
                      int(fr is not None)])
        self._pack_sources = (real, ints)  # references, kept for the layout test
        self._rb, self._rl = kernel.pack(kernel.REAL_FIELDS, real, np.float64)
        self._ib, self._il = kernel.pack(kernel.INT_FIELDS, ints, np.int64)
        self._y = np.zeros(len(self.names))  # all outputs of a call (the kernel writes them)
        self._u_next = np.zeros(N_INPUTS)  # this call's inputs; swapped with state.inputs
        self._stats = np.zeros(2, dtype=np.int64)  # (Newton iterations, steps) of a call

    def _rim_prepare(self) -> None:
        """The flexible ring's kernel arrays (kernel.rim); empty ones for the rigid ring."""
        rf = self.rim = self.model.rim
        if rf is None:
            self.n0 = self.n
            self._rim = (np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2, 0)),
                         np.zeros((0, 0)))
            self._rim_empty = (np.zeros(0), np.zeros((0, 0)))
            self._rim_res = (np.zeros((0, 2)), np.zeros(0))
            self._rim_out = (np.zeros(0), np.zeros((0, 4), np.int64), np.zeros(0, np.int64),
                             np.zeros((0, 4), np.int64))
            return
        self.n0 = rf.n0
        # rows of the coupling: U's column 3 f + c per ring flank f, the constant terms (c = 0)
        # first (the residual coordinates' rows), then the slopes along s (c = 1) of the zone
        # attachment (kernel.rim)
        cols, th, tab = rf.coupling_rows()
        self._rim = (cols, th, tab, np.zeros((len(cols), rf.n_modes)))
        self._rim_res = (rf.ctab, np.zeros(rf.n_res))  # residual compliance table, 1 / c now
        self._rim_empty = None
        self._rim_c = 2.0 * rf.zeta * rf.omega
        self._rim_w = np.arange(rf.n0 + rf.n_modes, rf.n0 + rf.n_coords)  # residual coords
        # U's rows of the residual coordinates: 1 on their own flank's constant term
        for r in range(rf.n_res):
            self.U[self._rim_w[r], 3 * rf.flanks[r]] = 1.0
        self._rim_out = self._rim_out_pack()

    def _rim_out_pack(self) -> tuple:
        """The data of the flexible ring's outputs in the kernel's packed form
        (kernel.rim.rim_outputs, RIM_OUT_REAL / RIM_OUT_INT)."""
        rf, nm, N = self.rim, self.names, self.model.n_planets
        fl = self.model.flanks
        pl = fl.planet[rf.flanks]
        # per planet, its drive ring flank and that zone's weight centroid along s [m]
        # (k_rp_eff takes the rim's approach there)
        rows = [int(np.flatnonzero((pl == j) & ~fl.back[rf.flanks])[0]) for j in range(N)]
        s_c = [float(rf.s_centroid[r]) for r in rows]
        n_out = len(rim_output_names(self.model))
        real = dict(react=rf.react, rim_c=self._rim_c,
                    support_force=np.asarray(rf.support_force).reshape(-1, rf.n_modes),
                    ur_tab=rf.ur_tab, ur_res=rf.ur_res,
                    planets=np.asarray(self.model.planet_angles, float),
                    keff_s=np.asarray(s_c, float))
        ints = dict(isc=[n_out] + [nm.index(k) for k in ("ring.tau", "ring.F_x", "ring.F_y",
                                                          "power.dissipated")],
                    res_planet=pl[:rf.n_res], keff_flank=rf.flanks[rows],
                    i_fn=[nm.index(f"mesh.rp[{j + 1}].F_n") for j in range(N)],
                    i_k=[nm.index(f"mesh.rp[{j + 1}].k") for j in range(N)])
        return (kernel.pack(kernel.RIM_OUT_REAL, real, np.float64) +
                kernel.pack(kernel.RIM_OUT_INT, ints, np.int64))

    def rim_attach(self, phi: float) -> None:
        """Attach the ring flanks to the rim at carrier angle phi (self._rim[3]; rows of U)."""
        if self.rim is None:
            return
        cols, th, tab, Gm = self._rim
        kernel.rim_attach(float(phi), th, tab, Gm, *self._rim_res)
        n0, m_ = self.n0, self.rim.n_modes
        for r, u in enumerate(cols):
            self.U[n0:n0 + m_, u] = Gm[r]

    def _rim_args(self, lhs) -> tuple:
        if self.rim is None:
            return self._rim + self._rim_empty + self._rim_res + self._rim_out
        return self._rim + (lhs[3], lhs[4]) + self._rim_res + self._rim_out

    def _lhs(self, h: float):
        key = h
        if key not in self._lhs_cache and self.rim is not None:
            m = self.model
            n0 = self.n0
            a = 1 + self.alpha
            J0 = m.M + a * (self.gamma * h * m.C + self.beta * h * h * m.K)
            J0inv = np.linalg.inv(J0[:n0, :n0])
            J0inv = 0.5 * (J0inv + J0inv.T)
            # the rim block is diagonal (M = I, C, K diagonal; the massless residual
            # coordinates' entries are set per step in the kernel): never in the dense inverse
            dinv = np.ones(self.n - n0)
            dinv[:self.rim.n_modes] = 1.0 / np.diag(J0)[n0:n0 + self.rim.n_modes]
            U0 = self.U[:n0]
            W = np.zeros((self.n, U0.shape[1]))
            W[:n0] = J0inv @ U0
            Q = U0.T @ W[:n0]
            cols = self._rim[0]
            Q0r = np.ascontiguousarray(Q[np.ix_(cols, cols)])
            if len(self._lhs_cache) > 8:
                self._lhs_cache.clear()
            self._lhs_cache[key] = (np.ascontiguousarray(J0inv), W, np.ascontiguousarray(Q),
                                    dinv, Q0r)
        if key not in self._lhs_cache:
            m = self.model
            J0 = m.M + (1 + self.alpha) * (self.gamma * h * m.C + self.beta * h * h * m.K)
            J0inv = np.linalg.inv(J0)
            J0inv = 0.5 * (J0inv + J0inv.T)
            W = J0inv @ self.U
            Q = self.U.T @ W
            if len(self._lhs_cache) > 8:
                self._lhs_cache.clear()
            self._lhs_cache[key] = (J0inv, np.ascontiguousarray(W), np.ascontiguousarray(Q))
        return self._lhs_cache[key]

    # ----------------------------------------------------------------------------------
    def cells_at(self, phi: float) -> None:
        fl = self.model.flanks
        kernel.flank_cells(phi, fl.s0, fl.sigma, fl.s_lo, fl.s_hi, fl.kappa, fl.z, fl.dz,
                           fl.len_factor, fl.time_varying, fl.k_const, fl.tab_s0, fl.tab_ds,
                           fl.tab_k, fl.tab_e, fl.lead_e, fl.p_bt, fl.advance, self.cs, self.cz,
                           self.ck, self.ce)
        er = self.errors
        if er.has_pitch:
            kernel.pitch_cells(phi, fl.s0, fl.sigma, fl.kappa, fl.z, fl.time_varying, fl.p_bt,
                               fl.advance, np.zeros(fl.n_flanks, np.bool_), er.pitch_a,
                               er.pitch_p, er.pitch_idx, self.cs, self.ck, self.ce)

    def gap_at(self, phi: float) -> np.ndarray:
        """The flanks' backlash less the run-outs' approach change at carrier angle phi."""
        gap = self.model.flanks.gap
        if not self.errors.has_runout:
            return gap
        out = np.empty_like(gap)
        kernel.runout_gap(phi, gap, self.errors.runout_rates, self.errors.runout_coef, out)
        return out

    def internal_forces(self, x, v, a_phi: float, wk: float = 1.0, wc: float = 0.0,
                        K=None, C=None, fr_p: np.ndarray | None = None) -> np.ndarray:
        """Non-inertial forces at (x, v) with the current cells; fills self.S (tangent).
        fr_p: the fractional mesh elements' states whose force to add (None: none, as in
        the statics, whose elements carry nothing)."""
        m = self.model
        out = np.zeros(self.n)
        self.rim_attach(x[m.i_phi])
        gap = self.gap_at(x[m.i_phi])
        kernel.internal_forces(x, v, m.K if K is None else K, m.C if C is None else C,
                               m.fl_dofs, m.fl_G,
                               self.cs, self.cz, self.ck, self.ce, gap,
                               m.mesh_eta,
                               wk, wc, m.i_phi, m.b_off, m.b_m, m.b_jd, m.b_jp, m.b_k, m.b_rad,
                               m.b_cxy, m.b_ctilt, m.b_rot_c, m.b_rot_s, m.gravity,
                               self._hload, a_phi,
                               self.g, self.gd, self.fm, self.S, self.active, out,
                               self.errors.has_clearance, self.Bp, self.kb, self.cb, self.pin_e,
                               self.errors.clearance, self._rim[0], self._rim[3],
                               self._rim_res[1])
        fr = m.mesh_frac
        if fr is not None and fr_p is not None and fr_p.size:
            # the fractional elements' force of the current state (their memory; the tangent
            # S keeps the elastic cells only: statics start with zero states)
            fm = np.zeros((m.flanks.n_flanks, 3))
            kernel.frac_state_forces(self.g, gap, self.cs, self.cz,
                                     self.ck, self.ce, fr_p, fr.rates, fr.weights,
                                     fr.mu, fm)
            kernel.scatter_flank_forces(fm, m.fl_dofs, m.fl_G, out)
        return out

    def _fr_zero(self) -> np.ndarray:
        """Fractional elements' states at rest or in (quasi-)static equilibrium: a Maxwell
        element carries no force at constant deflection."""
        fr = self.model.mesh_frac
        return np.zeros((self.model.flanks.n_flanks, 0 if fr is None else len(fr.rates), 3))

    def _clearance_tangent(self, x: np.ndarray) -> np.ndarray | None:
        """Statics: the planet bearings' dead-zone tangent less the linear bearing's (which K
        holds), in generalized coordinates [N/m]; None without clearance. Beyond the clearance
        the dead zone's tangent is k ((1 - c/|u|) I + (c/|u|) u u^T/|u|^2) in the radial plane;
        inside it the linear bearing's k I is kept (a modified Newton step: with zero radial
        stiffness a planet held only by its two meshes would make the tangent singular)."""
        er = self.errors
        if not er.has_clearance:
            return None
        T = np.zeros((self.n, self.n))
        for j, c in enumerate(er.clearance):
            if c <= 0.0:
                continue
            B = self.Bp[j, :2, :]
            u = B @ x - self.pin_e[j, :2]
            rho = float(np.hypot(u[0], u[1]))
            if rho <= c:
                continue
            k = self.kb[j, 0]
            uh = u / rho
            Jdz = k * ((1.0 - c / rho) * np.eye(2) + (c / rho) * np.outer(uh, uh))
            T += B.T @ (Jdz - k * np.eye(2)) @ B
        return T

    # ----------------------------------------------------------------------------------
    def initial_torques(self, inputs: FlangeInputs, alpha0: float, tau_start: float):
        """Flange torques (carrier, sun) on the gear set and rigid acceleration at t0.

        Rigid-body balance J_eff alpha = tau_c + ratio tau_s (J_eff = r^T M r). A speed-driven
        flange carries what the balance requires; speed/speed takes the carrier torque from
        ``tau_start`` (the initial twist).
        """
        m = self.model
        ratio = m.kin.ratio
        J = float(self.rigid @ m.M @ self.rigid)
        mc, ms = m.carrier_flange.mode, m.sun_flange.mode
        tc = inputs.carrier_tau if mc == "torque" else 0.0
        ts = inputs.sun_tau if ms == "torque" else 0.0
        speed = [k for k, md in (("carrier", mc), ("sun", ms)) if md == "speed"]
        if not speed:
            alpha = (tc + ratio * ts) / J
        elif len(speed) == 1:
            alpha = alpha0
            if speed[0] == "carrier":
                tc = J * alpha - ratio * ts
            else:
                ts = (J * alpha - tc) / ratio
        else:
            alpha = 0.0
            tc = tau_start
            ts = -tc / ratio
        return tc, ts, alpha

    def static_equilibrium(self, phi0: float, omega0: float, alpha0: float, tau_c: float,
                           tau_s: float, x_guess: np.ndarray | None = None,
                           max_iter: int = 60) -> np.ndarray:
        """Quasi-static equilibrium with the carrier at phi0 turning at omega0 (rate alpha0).

        Unknowns: all coordinates but phi_c. Speed-driven shafts are replaced by the torque they
        must carry; inertial loads of the rigid acceleration, centrifugal and rotating-frame
        stiffness terms and gravity are included. Newton on the contact active set.
        """
        m = self.model
        n = self.n
        K = m.K.copy()
        C = m.C.copy()
        F = np.zeros(n)
        for q, key in enumerate(self.speed_keys):
            tq = -self.speed_vec[q]
            K -= self.fext_k[q] * np.outer(tq, tq)
            C -= self.fext_c[q] * np.outer(tq, tq)
        # applied torques: torque flanges at their coordinate, speed flanges on the body
        t_c_vec = -shaft_twist_map(n, "carrier", {}, m.kin, m.i_phi, m.i_sun_thz)
        t_s_vec = -shaft_twist_map(n, "sun", {}, m.kin, m.i_phi, m.i_sun_thz)
        if m.carrier_flange.mode == "torque":
            F[m.flange_dofs["carrier"]] += tau_c
        elif m.carrier_flange.mode == "speed":
            F += tau_c * t_c_vec
        if m.sun_flange.mode == "torque":
            F[m.flange_dofs["sun"]] += tau_s
        elif m.sun_flange.mode == "speed":
            F += tau_s * t_s_vec
        F -= m.M @ self.rigid * alpha0
        if self.el_row is not None:  # the electrical damper's reference at the rotor speed
            F += self.fext_c[self.el_row] * omega0 * self.speed_vec[self.el_row]
        F += self.fext_base  # pin-error preload of the planet bearings
        free = np.array([i for i in range(n) if i != m.i_phi])
        x = np.zeros(n) if x_guess is None else x_guess.copy()
        x[m.i_phi] = phi0
        v = omega0 * self.rigid
        self.cells_at(phi0)
        self.rim_attach(phi0)  # the ring flanks' rows of U at this angle
        prev = None
        for it in range(max_iter):
            fi = self.internal_forces(x, v, alpha0, 1.0, 0.0, K, C)
            r = F - fi
            # start from all drive-flank cells loaded (an unloaded guess has no mesh stiffness)
            S = self._drive_tangent() if it == 0 and x_guess is None else self.S
            Kt = K + self.U @ _block_diag(S) @ self.U.T
            if self.rim is not None:  # the residual springs (kernel: rim_residual_force)
                Kt[self._rim_w, self._rim_w] += self._rim_res[1]
            Tc = self._clearance_tangent(x)
            if Tc is not None:
                Kt += Tc
            try:
                dx = np.linalg.solve(Kt[np.ix_(free, free)], r[free])
            except np.linalg.LinAlgError:
                # unloaded teeth just touching: the set floats within the backlash; take the
                # touching drive flanks as the (zero-force) support
                Kt = K + self.U @ _block_diag(self._drive_tangent()) @ self.U.T
                if self.rim is not None:
                    Kt[self._rim_w, self._rim_w] += self._rim_res[1]
                if Tc is not None:
                    Kt += Tc
                dx = np.linalg.solve(Kt[np.ix_(free, free)], r[free])
            x[free] += dx
            act = self.active > 0
            scale = max(np.abs(x[free]).max(), 1e-9)
            if prev is not None and np.array_equal(act, prev) and np.abs(dx).max() < 1e-10 * scale:
                break
            prev = act
        else:
            raise SolverError(f"static equilibrium did not converge in {max_iter} iterations "
                              f"(contact state keeps changing; check loads and backlash)")
        return x

    def _drive_tangent(self) -> np.ndarray:
        """Tangent S with every drive-flank cell loaded (current cells)."""
        fl = self.model.flanks
        S = np.zeros((fl.n_flanks, 3, 3))
        for f in np.flatnonzero(~fl.back):
            b = np.stack([np.ones_like(self.cs[f]), self.cs[f], self.cz[f]], -1).reshape(-1, 3)
            S[f] = (b * self.ck[f].reshape(-1, 1)).T @ b
        return S

    def initialize(self, t0: float, inputs: FlangeInputs, phi0: float = 0.0,
                   alpha0: float = 0.0, tau_start: float = 0.0,
                   rest: bool = False) -> np.ndarray:
        """Start at t0 in quasi-static equilibrium at the operating point; returns outputs.

        omega0 is the carrier speed: the carrier input speed if speed-driven, else the sun
        input speed / ratio if the sun is speed-driven, else ``inputs.carrier_w`` as the
        initial rotor speed of a torque-driven set.

        ``rest``: start at rest and undeformed (the unloaded equilibrium, zero velocity) with
        the load applied suddenly at t0+: torque inputs act at once, and speed-driven shafts
        get the flange angles of the loaded equilibrium, so the run settles to the same
        operating point as the equilibrium start. Needs omega0 = 0 (ConfigError otherwise).
        """
        m = self.model
        _check_inputs(inputs)
        self._hload = self.carrier_load(inputs.as_array())
        ratio = m.kin.ratio
        if m.carrier_flange.mode == "speed":
            omega0 = inputs.carrier_w
        elif m.sun_flange.mode == "speed":
            omega0 = inputs.sun_w / ratio
        else:
            omega0 = inputs.carrier_w
        if rest and (omega0 != 0.0 or any(w != 0.0 for w in self._speed_inputs(inputs))):
            raise ConfigError(f"init.state = 1 (rest) with initial carrier speed {omega0!r} "
                              f"rad/s (rule: a start from rest needs every initial speed 0)")
        tc, ts, alpha = self.initial_torques(inputs, alpha0, tau_start)
        x = self.static_equilibrium(phi0, omega0, alpha, tc, ts)
        v = omega0 * self.rigid
        a = alpha * self.rigid
        phi_f = np.zeros(len(self.fext_k))
        for q, key in enumerate(self.speed_keys):
            tq = -self.speed_vec[q]
            tau = tc if key == "carrier" else ts
            # twist = phi_f + tq.x must carry the torque tau
            phi_f[q] = tau / self.fext_k[q] - tq @ x
        if rest:  # undeformed at rest; phi_f keeps the loaded twist: a sudden load at t0+
            x = self.static_equilibrium(phi0, 0.0, 0.0, 0.0, 0.0)
        n_p = m.n_planets
        n_sl = 2 * n_p * m.flanks.n_slices  # slice loads of every mesh (K_Hbeta)
        st = SimState(t=float(t0), x=x, v=v, a=a, phi_f=phi_f, fprev=np.zeros(self.n),
                      kg_buf=np.zeros((64, 1 + n_p)), kg_idx=np.zeros(3, dtype=np.int64),
                      kg_last=np.zeros(n_p), kh_buf=np.zeros((64, n_sl)),
                      kh_last=np.zeros(n_sl), inputs=inputs.as_array(),
                      fr_p=self._fr_zero())
        self.state = st
        if rest:
            self._consistent_acceleration(st, inputs)  # out of balance: the load is sudden
        elif self.alpha != 0.0:
            self.cells_at(x[m.i_phi])
            fint = self.internal_forces(x, v, alpha)
            st.fprev = fint - self._fext(st, inputs)
        return self.outputs(record=True)

    def _fext(self, st: SimState, inputs: FlangeInputs) -> np.ndarray:
        f = self.fext_base.copy()
        w = self._speed_inputs(inputs)
        for q in range(len(self.fext_k)):
            f += (self.fext_k[q] * st.phi_f[q] + self.fext_c[q] * w[q]) * self.speed_vec[q]
        for q, key in enumerate(self.torque_keys):
            f[self.torque_dofs[q]] += inputs.carrier_tau if key == "carrier" else inputs.sun_tau
        return f

    def _speed_inputs(self, inputs: FlangeInputs) -> np.ndarray:
        return np.array([inputs.carrier_w if k == "carrier" else inputs.sun_w
                         for k in self.speed_keys] +
                        ([inputs.carrier_w] if self.el_row is not None else []), float)

    def _torque_inputs(self, inputs: FlangeInputs) -> np.ndarray:
        return np.array([inputs.carrier_tau if k == "carrier" else inputs.sun_tau
                         for k in self.torque_keys], float)

    # ----------------------------------------------------------------------------------
    def advance(self, t_next: float, inputs: FlangeInputs) -> np.ndarray:
        """Integrate to t_next with the inputs held; returns the outputs at t_next.

        Transactional: if a step does not converge or the state becomes non-finite, a
        SolverError is raised and the state is the one before the call.
        """
        return self.advance_u(t_next, inputs.as_array())

    def carrier_load(self, u) -> np.ndarray:
        """The kernel's carrier load [F_x F_y F_z M_x M_y] about the carrier centre (housing
        frame) from inputs u[4:9], whose force acts at z_a = loads.axial_position on the axis:
        M += (0, 0, z_a) x F."""
        u = np.asarray(u, float)
        hl = np.zeros(5)
        hl[:len(u) - 4] = u[4:9]
        if self._z_load != 0.0:
            hl[3] -= self._z_load * hl[1]
            hl[4] += self._z_load * hl[0]
        return hl

    def advance_u(self, t_next: float, u, out: np.ndarray | None = None) -> np.ndarray:
        """advance() with the inputs as a sequence (carrier w, carrier tau, sun w, sun tau[,
        carrier F_x, F_y, F_z, M_x, M_y]) [rad/s, N m, N]. With ``out`` (a float array of
        len(names)) the outputs are written into it and it is returned: no allocation per call
        (the FMU's path); on failure ``out`` is left as it was. Without, a new array."""
        st = self.state
        if st is None:
            raise SolverError("advance() before initialize()")
        # preallocated: this call's inputs go into a spare vector, which becomes st.inputs
        # on success (the previous one becomes the spare)
        u1 = self._u_next
        nu = len(u)
        u1[:nu] = u
        if nu < N_INPUTS:
            u1[nu:] = 0.0
        if not isfinite(sum(u1.tolist())):  # cheaper than np.isfinite or .sum() per call
            _check_inputs(FlangeInputs(*u1))
        dt = t_next - st.t
        if not (dt > 0.0) or not isfinite(dt):
            raise ConfigError(f"step to t = {t_next} from t = {st.t} (rule: t_next > t)")
        n_sub = max(1, ceil(dt / self.h - 1e-9))
        # rounded to 1e-15 s so that the step (and its cached factorisation) depends only on
        # the call, not on rounding history: restored states continue bit-identically
        h = round(dt / n_sub, 15)
        a_before = None
        if self.input_hold == "linear":
            u0 = st.inputs
        else:
            u0 = u1
            if not np.array_equal(u1, st.inputs):
                a_before, fprev_before = st.a.copy(), st.fprev.copy()
                self._consistent_acceleration(st, FlangeInputs(*u1))
        lhs = self._lhs(h)
        J0inv, W, Q = lhs[:3]
        _kg_make_room(st)
        stats = self._stats
        if out is None:
            y = self._y
        else:
            if out.shape != self._y.shape or out.dtype != np.float64:
                raise ValueError(f"advance_u out: shape {out.shape}, dtype {out.dtype} (rule: "
                                 f"float64 of shape {self._y.shape})")
            y = out
        # the kernel restores x, v, a, phi_f and fprev itself when it fails
        if self._z_load != 0.0:  # the kernel takes the load about the carrier centre
            u0, u1k = u0.copy(), u1.copy()
            u0[4:9] = self.carrier_load(u0)
            u1k[4:9] = self.carrier_load(u1)
        else:
            u1k = u1
        rc = kernel.advance_outputs(n_sub, h, st.x, st.v, st.a, st.phi_f, st.fprev, u0, u1k,
                                    J0inv, W, Q, self._rb, self._rl, self._ib, self._il,
                                    self.cs, self.cz, self.ck, self.ce, stats, st.kg_buf,
                                    st.kg_idx, st.kg_last, st.kh_buf, st.kh_last, True,
                                    y, st.fr_p, *self._rim_args(lhs))
        if rc != 0:
            if a_before is not None:
                st.a, st.fprev = a_before, fprev_before
            done = int(stats[1])
            what = "non-finite state" if rc < 0 else "contact iteration did not converge"
            raise SolverError(f"internal step {abs(rc)} of {n_sub} (h = {h:.3g} s) from "
                              f"t = {st.t + done * h:.6g} s: {what}; state left at "
                              f"t = {st.t:.6g} s")
        st.steps += int(stats[1])
        st.iterations += int(stats[0])
        st.t = float(t_next)
        self._u_next, st.inputs = st.inputs, u1
        return y if out is not None else y.copy()

    def _consistent_acceleration(self, st: SimState, inputs: FlangeInputs) -> None:
        """Held inputs jump at a communication point: restart from the acceleration that
        balances the new forces. Newmark started from the old acceleration is only first-order
        accurate across such a jump."""
        m = self.model
        if not hasattr(self, "_Minv"):
            if self.rim is not None and self.rim.n_res:  # massless residual coordinates:
                keep = np.setdiff1d(np.arange(self.n), self._rim_w)  # their accel. stays 0
                self._Minv = np.zeros((self.n, self.n))
                self._Minv[np.ix_(keep, keep)] = np.linalg.inv(m.M[np.ix_(keep, keep)])
            else:
                self._Minv = np.linalg.inv(m.M)
        self.cells_at(st.x[m.i_phi])
        fext = self._fext(st, inputs)
        self._hload = self.carrier_load(inputs.as_array())
        a = st.a
        for _ in range(2):  # the Euler term depends on the carrier acceleration itself
            fint = self.internal_forces(st.x, st.v, a[m.i_phi], fr_p=st.fr_p)
            a = self._Minv @ (fext - fint)
        st.a = a
        if self.alpha != 0.0:
            st.fprev = fint - fext

    # ----------------------------------------------------------------------------------
    def get_state(self) -> SimState:
        return self.state.copy()

    def set_state(self, state: SimState) -> None:
        self.state = state.copy()

    # ----------------------------------------------------------------------------------
    def outputs(self, record: bool = False) -> np.ndarray:
        """Output vector (see output_names) at the current state; kpi.K_gamma is the cycle
        mean of what has been recorded (advance records every communication point; record
        adds this one)."""
        st = self.state
        y = np.zeros(len(self.names))
        lhs = self._lhs(self.h)
        J0inv, W, Q = lhs[:3]
        if record:
            _kg_make_room(st)
        kernel.advance_outputs(0, self.h, st.x, st.v, st.a, st.phi_f, st.fprev, st.inputs,
                               st.inputs, J0inv, W, Q, self._rb, self._rl, self._ib, self._il,
                               self.cs, self.cz, self.ck, self.ce, np.zeros(2, np.int64),
                               st.kg_buf, st.kg_idx, st.kg_last, st.kh_buf, st.kh_last, record,
                               y, st.fr_p, *self._rim_args(lhs))
        return y

    def _stress_prepare(self) -> None:
        """Stress tables along s per flank (model.stress_tables; zeros without gear geometry)."""
        from ..model.stress_tables import model_stress_tables
        t = model_stress_tables(self.model)
        self._st_args = (t["tab_h"], t["tab_fa"], t["tab_fb"], t["n_f"])


def rim_output_names(model: LumpedModel) -> tuple[str, ...]:
    """Names of the flexible ring's outputs (none for the rigid ring)."""
    rf = model.rim
    if rf is None:
        return ()
    return rim_output_names_for(len(rf.support_angles), model.n_planets)


def rim_output_names_for(n_supports: int, n_planets: int) -> tuple[str, ...]:
    """The flexible ring's output names for n_supports discrete supports (0: a foundation,
    no support outputs) and n_planets planets."""
    return tuple(f"ring.support[{k}].{c}" for k in range(1, n_supports + 1)
                 for c in ("F_r", "F_t")) + \
        tuple(f"ring.u_r_at_p[{j}]" for j in range(1, n_planets + 1)) + \
        tuple(f"ring.k_rp_eff[{j}]" for j in range(1, n_planets + 1))


def model_errors_of(model: LumpedModel):
    """The model's error data; a model assembled without a config gets the ideal set."""
    from ..model.errors import ModelErrors
    F = model.flanks.n_flanks
    return ModelErrors(pin=np.zeros((model.n_planets, 2)), clearance=np.zeros(model.n_planets),
                       runout_rates=np.zeros(3), runout_coef=np.zeros((F, 6)),
                       pitch_a=np.zeros((F, 1)), pitch_p=np.zeros((F, 1)),
                       pitch_idx=np.zeros((F, 6), np.int64), pitch_tables={})


def pin_preload(model: LumpedModel) -> np.ndarray:
    """Constant generalized force of the planet bearings' rest offsets (pin errors, carrier
    run-out): the bearing force is -k (B q - e), so e enters as B^T k e on the right-hand side
    [N, N m]. Zero (bit for bit) for the ideal set."""
    f = np.zeros(model.n_dof)
    er = model.errors
    if er is None or not er.has_pin:
        return f
    for j, psi in enumerate(model.planet_angles):
        e = np.zeros(6)
        e[:2] = er.pin[j]
        if not np.any(e):
            continue
        # the model's bearing map: with carrier wind-up the condensed one, for which the
        # preload stays B'^T k e exactly (docs/model.md §3a)
        f += model.planet_bearing_maps[j].T @ (model.planet_bearings[j] * e)
    return f


def _kg_make_room(st: SimState) -> None:
    """Room for one more K_gamma (and K_Hbeta) row: if the buffer is full, drop rows before the
    window or double it."""
    s, e = int(st.kg_idx[0]), int(st.kg_idx[1])
    if e < st.kg_buf.shape[0]:
        return
    if s > 0:
        st.kg_buf[:e - s] = st.kg_buf[s:e]
        st.kh_buf[:e - s] = st.kh_buf[s:e]
        st.kg_idx[0], st.kg_idx[1] = 0, e - s
    else:
        st.kg_buf = np.concatenate([st.kg_buf, np.zeros_like(st.kg_buf)])
        st.kh_buf = np.concatenate([st.kh_buf, np.zeros_like(st.kh_buf)])


def _block_diag(S: np.ndarray) -> np.ndarray:
    F = S.shape[0]
    out = np.zeros((3 * F, 3 * F))
    for f in range(F):
        out[3 * f:3 * f + 3, 3 * f:3 * f + 3] = S[f]
    return out


def _check_inputs(inputs: FlangeInputs) -> None:
    for name, val in zip(("carrier.w_in", "carrier.tau_in", "sun.w_in", "sun.tau_in",
                          "carrier.F_x_in", "carrier.F_y_in", "carrier.F_z_in",
                          "carrier.M_x_in", "carrier.M_y_in"), inputs.as_array()):
        if not np.isfinite(val):
            raise ConfigError(f"input {name} = {val} (rule: finite number)")


# --------------------------------------------------------------------------------------
Profile = "callable t -> FlangeInputs"


def run(model: LumpedModel, profile, t_end: float, dt: float, t0: float = 0.0,
        h: float | None = None, phi0: float = 0.0, tau_start: float = 0.0,
        progress: bool = False) -> pd.DataFrame:
    """Whole load case: inputs from ``profile(t)`` sampled at each output time and held
    over the next interval (as an FMI master does); returns a DataFrame indexed by time."""
    sim = Simulator(model, h=h)
    n_out = int(round((t_end - t0) / dt))
    times = t0 + dt * np.arange(n_out + 1)
    rows = np.zeros((n_out + 1, len(sim.names)))
    rows[0] = sim.initialize(t0, profile(t0), phi0=phi0, tau_start=tau_start)
    it = range(1, n_out + 1)
    if progress:
        from tqdm import tqdm
        it = tqdm(it, desc="simulate", unit="step")
    for i in it:
        rows[i] = sim.advance(times[i], profile(times[i - 1]))
    import pandas as pd  # here, not at the top: the FMU never needs it (0.4 s of import)
    df = pd.DataFrame(rows, index=pd.Index(times, name="time"), columns=list(sim.names))
    return df
