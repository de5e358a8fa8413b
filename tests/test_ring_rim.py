"""The flexible ring's rim (fmu_gearbox/model/ring_rim.py) against closed forms.

* free thin ring: inextensional ring bending, omega_n^2 = EI/(rho A R^4) n^2 (n^2-1)^2/(n^2+1)
  (Love; Hoppe 1871), modes in pairs;
* thick ring: the continuum Timoshenko ring (extensible, shear, rotary inertia; the in-plane
  theory of Rao & Sundararajan 1969 / Kirkhope 1976) solved exactly for wave number n by the
  Fourier ansatz u_r = a cos n theta, u_t = b sin n theta, psi = c sin n theta: the 3x3 cubic
  frequency equation det(K_n - omega^2 M_n) = 0; and the breathing mode omega_0^2 = E/(rho R^2);
* static: N equal radial point loads (Roark, thin circular rings), derived here by Castigliano
  with bending, membrane and shear energy;
* supports: reactions balance the loads; rigid modes on soft supports at sqrt(k/m), sqrt(k_t/J);
* reduction: frequencies and static deflection against the unreduced model, convergence in order.
"""
from __future__ import annotations

import dataclasses
from math import pi

import numpy as np
import pytest
from scipy.linalg import eigh

from fmu_gearbox.errors import ConfigError
from fmu_gearbox.model.ring_rim import (SHEAR_COEFFICIENT, RimModes, RimSpec, rim_matrices,
                                        residual_at, rim_modes, rim_static, shapes_at)

E, NU, RHO = 2.06e11, 0.3, 7830.0


def _props(spec):
    """A, I, G of the rectangular rim section."""
    A = spec.thickness * spec.width
    I = spec.width * spec.thickness ** 3 / 12.0
    return A, I, E / (2.0 * (1.0 + NU))


def _harmonic(shape_ur):
    """Dominant Fourier wave number of a radial mode shape tabulated on a uniform grid."""
    return int(np.argmax(np.abs(np.fft.rfft(shape_ur))))


def _flexural(modes, n_max):
    """Frequencies [rad/s] of the first two modes with wave number n = 2..n_max (u_r harmonic)."""
    out = {}
    for i, w in enumerate(modes.omega):
        n = _harmonic(modes.shapes[:, i, 0])
        if 2 <= n <= n_max and len(out.setdefault(n, [])) < 2:
            out[n].append(w)
    return out


def _timoshenko_ring(spec, n):
    """Exact frequencies [rad/s] of wave number n >= 1 of the continuum Timoshenko ring."""
    A, I, G = _props(spec)
    R = spec.radius_neutral
    EA, GA, EI = E * A, SHEAR_COEFFICIENT * G * A, E * I
    mu = RHO * A + spec.tooth_mass_per_length
    j = RHO * I + spec.tooth_inertia_per_length
    v_eps = np.array([1.0, n, 0.0]) / R          # eps   = (a + n b) / R
    v_gam = np.array([n / R, 1.0 / R, -1.0])      # gamma = (b + n a) / R - c
    v_kap = np.array([0.0, 0.0, n / R])           # kappa = n c / R
    Kn = EA * np.outer(v_eps, v_eps) + GA * np.outer(v_gam, v_gam) + EI * np.outer(v_kap, v_kap)
    Mn = np.diag([mu, mu, j])
    return np.sqrt(eigh(Kn, Mn, eigvals_only=True))


THIN = RimSpec(radius_neutral=0.8, thickness=0.016, width=0.3, E=E, nu=NU, rho=RHO,
               tooth_mass_per_length=0.0, k_radial=1e-3, k_tangential=1e-3)   # h/R = 0.02


def test_free_thin_ring_inextensional_bending():
    modes = rim_modes(THIN)
    A, I, _ = _props(THIN)
    R = THIN.radius_neutral
    fl = _flexural(modes, 5)
    n = np.arange(2, 6)
    w_cf = np.sqrt(E * I / (RHO * A * R ** 4) * n ** 2 * (n ** 2 - 1) ** 2 / (n ** 2 + 1))
    w_fe = np.array([fl[k][0] for k in n])
    # ratios f_n / f_2 within 1 % (the test) and each frequency within 1 % (its mass)
    assert np.allclose((w_fe / w_fe[0]) / (w_cf / w_cf[0]), 1.0, atol=0.01)
    assert np.allclose(w_fe / w_cf, 1.0, atol=0.01)
    # pairs: cos and sin partner of each wave number, degenerate
    for k in n:
        assert len(fl[k]) == 2 and abs(fl[k][1] / fl[k][0] - 1.0) < 1e-6
    # the unreduced model gives the same (its 4th.. frequencies are the n = 2 pair)
    assert abs(modes.full_freqs[3] / w_cf[0] - 1.0) < 0.01


def test_free_ring_pairs_with_soft_discrete_supports():
    spec = dataclasses.replace(THIN, n_supports=8, support_angle0=0.05)
    fl = _flexural(rim_modes(spec), 5)
    for k in range(2, 6):
        assert abs(fl[k][1] / fl[k][0] - 1.0) < 1e-6


def test_thick_ring_timoshenko_and_breathing():
    # h/R = 0.25 with teeth (mass and rotary inertia): shear and rotary inertia matter here
    spec = RimSpec(radius_neutral=0.4, thickness=0.1, width=0.2, E=E, nu=NU, rho=RHO,
                   tooth_mass_per_length=RHO * 0.2 * 0.02, tooth_inertia_per_length=0.05,
                   k_radial=1e-3, k_tangential=1e-3)
    modes = rim_modes(spec)
    fl = _flexural(modes, 6)
    A, I, _ = _props(spec)
    R = spec.radius_neutral
    mu = RHO * A + spec.tooth_mass_per_length
    for n in range(2, 7):
        w_ex = _timoshenko_ring(spec, n)[0]
        assert abs(fl[n][0] / w_ex - 1.0) < 0.002, n
    # the closed form is not the thin-ring one: at n = 6 the thin formula is 32 % high
    w_thin6 = np.sqrt(E * I / (mu * R ** 4) * 36 * 35 ** 2 / 37)
    assert _timoshenko_ring(spec, 6)[0] / w_thin6 < 0.9
    # breathing (n = 0, pure hoop extension): omega_0^2 = EA / (mu R^2), from the full model
    M, K, dofs = rim_matrices(spec)
    lam, Phi = eigh(K, M)
    ur = Phi[0::3, :]
    breathing = [i for i in range(len(lam))
                 if np.std(ur[:, i]) < 1e-3 * np.abs(ur[:, i]).mean() and lam[i] > 1.0]
    w0 = np.sqrt(lam[breathing[0]])
    assert abs(w0 / np.sqrt(E * A / (mu * R ** 2)) - 1.0) < 0.005


def _castigliano_radial_loads(spec, N, P):
    """Inward deflection [m] under and midway between N equal inward radial loads P [N] on a
    free ring: Castigliano with bending, membrane and shear energy. Per half-bay 0 <= phi <=
    alpha = pi/N from a load, hoop force T = -P/(2 sin alpha), N(phi) = T cos(alpha - phi),
    V = -T sin(alpha - phi), M = T R (sin(alpha)/alpha - cos(alpha - phi)) (the redundant
    moment from zero rotation at the symmetry sections). The mid-bay deflection uses N dummy
    loads Q there (their fields are the same shifted by alpha, shear of opposite sign)."""
    A, I, G = _props(spec)
    R = spec.radius_neutral
    EA, GA, EI = E * A, SHEAR_COEFFICIENT * G * A, E * I
    a = pi / N
    s = np.sin(a)
    c2 = P / (4.0 * s ** 2)          # T dT/dP
    Igg = a / 2 + np.sin(2 * a) / 4 - s ** 2 / a
    under = 2 * c2 * R * (R ** 2 / EI * Igg + (a / 2 + np.sin(2 * a) / 4) / EA
                          + (a / 2 - np.sin(2 * a) / 4) / GA)
    Igq = -s ** 2 / a + (a * np.cos(a) + s) / 2
    mid = 2 * c2 * R * (R ** 2 / EI * Igq + (a * np.cos(a) + s) / (2 * EA)
                        - (s - a * np.cos(a)) / (2 * GA))
    return under, mid


@pytest.mark.parametrize("N", [2, 3, 4])
def test_static_equal_radial_loads_roark(N):
    # h/R = 0.1: membrane and shear are ~1 % of the deflection; the foundation (1e-3 EI/R^4,
    # only there to make K regular) changes it by < 1e-4
    spec = RimSpec(radius_neutral=0.6, thickness=0.06, width=0.3, E=E, nu=NU, rho=RHO,
                   tooth_mass_per_length=0.0, k_radial=1e4, k_tangential=1e4)
    P = 1e5
    th0 = 0.1234                                    # loads between nodes
    ang = th0 + 2 * pi * np.arange(N) / N
    field = rim_static(spec, ang, -P, 0.0)
    under, mid = _castigliano_radial_loads(spec, N, P)
    if N == 2:   # Roark's two opposite loads: diameter change 0.1488 / 0.1366 P R^3 / EI
        A, I, _ = _props(spec)
        assert abs(2 * under / (0.1488 * P * spec.radius_neutral ** 3 / (E * I)) - 1) < 0.02
    u_under = -field.at(ang)[:, 0]
    u_mid = -field.at(ang + pi / N)[:, 0]
    assert np.allclose(u_under / under, 1.0, atol=0.02)
    assert np.allclose(u_mid / mid, 1.0, atol=0.02)


REAL = RimSpec(radius_neutral=0.85, thickness=0.07, width=0.32, E=E, nu=NU, rho=RHO,
               tooth_mass_per_length=RHO * 0.32 * 0.03, n_supports=12,
               support_radius=0.85 + 0.035, support_angle0=0.1, k_radial=2e9, k_tangential=2e9)
R_LOAD = 0.85 - 0.035 - 0.02                       # a ring-mesh contact point inside the rim
PLANETS = 0.37 + 2 * pi * np.arange(3) / 3          # not on nodes
F_R, F_T = 3.2e5, 1e6        # planet-like: mostly tangential, separating force outward


def _at_radius(modes, ang, r):
    """Shapes (len(ang), m, 2): u_r and u_t(r) = u_t - (R - r) psi per modal coordinate."""
    T = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -(modes.radius - r)]])
    return np.einsum("ac,pmc->pma", T, shapes_at(modes, ang))


def _modal_static(modes, ang, F_r, F_t, r):
    """Static modal coordinates q = Phi^T F / omega^2 under point loads at radius r."""
    return (_at_radius(modes, ang, r) @ np.array([F_r, F_t])).sum(0) / modes.omega ** 2


def _reduced_static(modes, ang, F_r, F_t, r):
    """Deflection u_r, u_t(r) [m] at angles ang under the point loads, from the m coordinates."""
    return np.einsum("pma,m->pa", _at_radius(modes, ang, r), _modal_static(modes, ang, F_r, F_t, r))


def test_support_reactions_balance_the_load():
    field = field0 = rim_static(REAL, PLANETS, F_R, F_T, r_load=R_LOAD)
    sa = REAL.n_supports
    ts = REAL.support_angle0 + 2 * pi * np.arange(sa) / sa
    Fs = field.support_force
    er = lambda t: np.stack([np.cos(t), np.sin(t)], 1)
    et = lambda t: np.stack([-np.sin(t), np.cos(t)], 1)
    F_app = (F_R * er(PLANETS) + F_T * et(PLANETS)).sum(0)
    F_sup = (Fs[:, :1] * er(ts) + Fs[:, 1:] * et(ts)).sum(0)
    scale = np.hypot(F_R, F_T) * 3
    assert np.abs(F_app + F_sup).max() < 1e-9 * scale
    # moment about the centre: tangential forces times their radii. Off the nodes the element
    # geometry (a parabola through its three nodes) lies ~1e-7 R inside the circle, so the
    # lever arms differ by that much; on the nodes the balance is exact.
    M_app = 3 * F_T * R_LOAD
    M_sup = (Fs[:, 1] * REAL.support_radius).sum()
    assert abs(M_app + M_sup) < 1e-5 * abs(M_app)
    on_nodes = dataclasses.replace(REAL, support_angle0=0.0)
    node = 2 * pi / (2 * REAL.elements)
    field = rim_static(on_nodes, 7 * node + 2 * pi * np.arange(3) / 3, F_R, F_T, r_load=R_LOAD)
    M_sup = (field.support_force[:, 1] * REAL.support_radius).sum()
    assert abs(M_app + M_sup) < 1e-9 * abs(M_app)
    # the reduced model's support forces (support_force per modal coordinate) balance too: the
    # rigid motions are in its basis
    modes = rim_modes(REAL)
    q = _modal_static(modes, PLANETS, F_R, F_T, R_LOAD)
    Fs = modes.support_force @ q
    F_sup = (Fs[:, :1] * er(ts) + Fs[:, 1:] * et(ts)).sum(0)
    assert np.abs(F_app + F_sup).max() < 1e-9 * scale
    assert np.abs(Fs - field0.support_force).max() < 0.05 * np.abs(field0.support_force).max()


def test_rigid_modes_on_soft_supports_and_offset_sign():
    h, R, Rs = 0.08, 0.85, 0.85 + 0.05
    spec = RimSpec(radius_neutral=R, thickness=h, width=0.3, E=E, nu=NU, rho=RHO,
                   tooth_mass_per_length=200.0, tooth_inertia_per_length=0.3, n_supports=8,
                   support_radius=Rs, k_radial=1e7, k_tangential=3e7, n_modes=20)
    modes = rim_modes(spec)
    A, I, _ = _props(spec)
    m_tot = RHO * pi * ((R + h / 2) ** 2 - (R - h / 2) ** 2) * spec.width + 2 * pi * R * 200.0
    # annulus polar inertia plus the teeth (at R, with their own rotary inertia)
    J = (RHO * spec.width * pi * ((R + h / 2) ** 4 - (R - h / 2) ** 4) / 2
         + 2 * pi * R * (200.0 * R ** 2 + 0.3))
    w_xy = np.sqrt(8 * (1e7 + 3e7) / 2 / m_tot)
    w_rot = np.sqrt(8 * 3e7 * Rs ** 2 / J)
    w = modes.omega[:3]
    i_rot = int(np.argmin(np.abs(w - w_rot)))
    assert abs(w[i_rot] / w_rot - 1) < 0.005
    others = np.delete(w, i_rot)
    assert np.allclose(others / w_xy, 1.0, atol=0.005)
    # the rotation mode: u_t(r) = u_t - (R - r) psi = r phi, i.e. u_t = R psi, u_r = 0
    sh = modes.shapes[:, i_rot, :]
    phi = sh[:, 2].mean()
    # (to 0.5 %: the supports bend the rim a little; the wrong sign of the offset would be off
    # by 2 (R - r) / r = 10 %)
    assert np.allclose(sh[:, 1], R * phi, rtol=5e-3)
    assert np.abs(sh[:, 0]).max() < 5e-3 * abs(R * phi)
    r = R - h / 2
    assert np.allclose(sh[:, 1] - (R - r) * sh[:, 2], r * phi, rtol=5e-3)


def test_reduction_frequencies_and_static_convergence():
    """Frequencies below 2 kHz are exact (true modes are in the basis). The static deflection
    under three planet loads converges with the order; at the default order the m coordinates
    alone miss ~12 % of this (membrane-dominated) deflection -- no fixed 50-vector basis does
    better for loads at arbitrary angles (the trace-optimal static basis of 50 misses 9 %) --
    and with the tabulated residual flexibility (RimModes.residual, diagonal in angle, added
    in series at each load) the error falls below the issue's 0.5 % (0.4 % measured)."""
    full = rim_static(REAL, PLANETS, F_R, F_T, r_load=R_LOAD)
    u_full = full.at(PLANETS, radius=R_LOAD)[:, :2]
    errs = []
    for m in (20, 30, 50, 70):
        modes = rim_modes(dataclasses.replace(REAL, n_modes=m))
        u = _reduced_static(modes, PLANETS, F_R, F_T, R_LOAD)
        errs.append(np.abs(u - u_full).max() / np.abs(u_full).max())
        if m == RimSpec.n_modes:
            below = modes.full_freqs < 2 * pi * 2000.0
            assert below.sum() >= 10
            assert np.allclose(modes.omega[:below.sum()], modes.full_freqs[below], rtol=0.005)
            M, K, _ = rim_matrices(REAL)
            assert np.allclose(modes.full_freqs[:20], np.sqrt(eigh(K, M, eigvals_only=True)[:20]))
            # residual flexibility at the load angles, for the contact point at R_LOAD
            G = residual_at(modes, PLANETS, radius=R_LOAD)
            u_res = u + G @ np.array([F_R, F_T])
            err_res = np.abs(u_res - u_full).max() / np.abs(u_full).max()
            assert err_res < 0.005 and err_res < 0.1 * errs[-1]  # issue 15: 0.5 %
    assert all(b < a for a, b in zip(errs, errs[1:])), errs


def test_shapes_at_interpolates_between_grid_points():
    # a static field of the unreduced model, tabulated like a mode shape, read back between
    # the grid points (and beyond 2 pi): the interpolation matches the FE field to 1e-6 of its range
    field = rim_static(REAL, PLANETS, F_R, F_T, r_load=R_LOAD)
    n_a = 8 * REAL.elements
    grid = np.arange(n_a) * 2 * pi / n_a
    tab = RimModes(np.ones(1), grid, field.at(grid)[:, None, :], REAL.radius_neutral,
                   np.zeros(0), np.zeros((0, 2, 1)), np.ones(1))
    th = np.random.default_rng(1).uniform(-2 * pi, 4 * pi, 500)
    got = shapes_at(tab, th)[:, 0, :]
    want = field.at(th)
    assert np.all(np.abs(got - want).max(0) < 1e-6 * np.ptp(want, axis=0))


def test_validation_names_field_value_rule():
    with pytest.raises(ConfigError, match="thickness"):
        rim_modes(dataclasses.replace(THIN, thickness=-1.0))
    with pytest.raises(ConfigError, match="n_modes"):
        rim_modes(dataclasses.replace(THIN, n_modes=10_000))


def test_zone_static_is_the_superposition_of_point_loads():
    """ring_rim.zone_static (one factorisation, the zone's load vector assembled at once)
    against point loads solved one by one with rim_static: a unit load spread over five
    points of a contact zone (different angles, radii, directions, weights) gives the weighted
    mean approach sum_s sum_s' w_s w_s' n_s . u_s(load at s') and the neutral-axis u_r at the
    zone's centre, to 1e-9."""
    from fmu_gearbox.model.ring_rim import zone_static
    off = np.array([-0.04, -0.02, 0.0, 0.015, 0.03])
    rad = R_LOAD + np.array([0.004, 0.002, 0.0, -0.002, -0.003])
    ang_n = np.array([0.35, 0.33, 0.36, 0.38, 0.34])  # direction of each unit force
    n_r, n_t = np.cos(ang_n), np.sin(ang_n)
    w = np.array([0.1, 0.25, 0.3, 0.2, 0.15])
    centers = np.array([0.3, 1.234])
    c, ur = zone_static(REAL, centers, off, n_r, n_t, rad, w)
    for ic, c0 in enumerate(centers):
        app = 0.0
        u_c = 0.0
        for q in range(5):  # load at point q, observed at every point s
            fld = rim_static(REAL, [c0 + off[q]], n_r[q], n_t[q], r_load=rad[q])
            for s_ in range(5):
                u = fld.at([c0 + off[s_]], rad[s_])[0]
                app += w[s_] * w[q] * (n_r[s_] * u[0] + n_t[s_] * u[1])
            u_c += w[q] * fld.at([c0])[0, 0]
        assert c[ic] == pytest.approx(app, rel=1e-9)
        assert ur[ic] == pytest.approx(u_c, rel=1e-9)
        assert app > 0  # a load along (n_r, n_t) moves its points that way
