"""The flexible ring's coordinates in the step (model/ring_flex.py, docs/model.md "Flexible
ring: the moving attachment"): the ring flanks' attachment at the carrier angle, their share
of the flank kinematics and forces, and of the Woodbury matrices.

Layout: the last m + n_res coordinates, x[n0:n0 + m] the rim's modal coordinates eta,
x[n0 + m + r] ring flank r's residual deflection w_r (n_res = 0 or the number of ring flanks;
n0 = n - m - n_res). Row r of the coupling is U's column rim_fl[r] = 3 f + c: ring flank f's
term c (0: constant, 1: the slope along s) gains sum_k Gm[r, k] eta_k (model/ring_flex.py:
the zone attachment's affine fit a0 + a1 s, or the pitch point's a0 alone); the first n_res
rows are the flanks' constant terms, which also gain w_r. w_r is massless: the
residual flexibility c_r (what the m modes miss of a point load there) in series with the
mesh, k_r w_r + F_r = 0 with k_r = 1 / c_r at the current angle (kres). Its velocity is
Newmark's (the trapezoidal rate of w_r) and enters the flank's approach rate like the other
coordinates', so that the Newton iteration stays exact (leaving it out of the rate, a
quasi-static reading, cost 5.4 instead of 2.5 iterations per step). The block
of these coordinates in the Newmark iteration matrix is diagonal (1 / dinv), so it never
enters the dense J0^{-1}; the time-varying columns of U add D^{-1} g to W's rows and
g_r D^{-1} g_s to Q's ring-flank entries (rim_lhs)."""
import numpy as np
from numba import njit

from .jit import JIT
from .pack import _v1, _v2


@njit(**JIT)
def _grid(phi, theta_r, n_g):
    """(i, c): angle phi + theta_r lies a fraction c from node i to i + 1 of a uniform periodic
    grid of n_g intervals over [0, 2 pi]."""
    u = (phi + theta_r) * (n_g / (2.0 * np.pi))
    u -= np.floor(u / n_g) * n_g
    i = int(u)
    if i > n_g - 1:
        i = n_g - 1
    return i, u - i


@njit(**JIT)
def rim_attach(phi, theta, tab, Gm, ctab, kres):
    """Gm[r] = attachment coefficients of ring flank r at carrier angle phi: tab[r] (uniform
    periodic grid over [0, 2 pi], last node = first) linearly interpolated at phi + theta[r];
    kres[r] = 1 / (residual compliance ctab[r] there) when there are residual coordinates."""
    n_g = tab.shape[1] - 1
    m = tab.shape[2]
    nres = ctab.shape[0]
    for r in range(theta.shape[0]):
        i, c = _grid(phi, theta[r], n_g)
        for k in range(m):
            Gm[r, k] = tab[r, i, k] + c * (tab[r, i + 1, k] - tab[r, i, k])
        if r < nres:
            kres[r] = 1.0 / (ctab[r, i] + c * (ctab[r, i + 1] - ctab[r, i]))


@njit(**JIT)
def rim_kinematics(x, rim_fl, Gm, nres, skip, out_g):
    """out_g[f, c] += sum_k Gm[r, k] x[n0 + k] (+ x[n0 + m + r] for r < nres) for row r of
    the rim coupling, U column rim_fl[r] = 3 f + c, flank f not skipped."""
    m = Gm.shape[1]
    n0 = x.shape[0] - m - nres
    for r in range(rim_fl.shape[0]):
        f = rim_fl[r] // 3
        if skip[f]:
            continue
        acc = 0.0
        for k in range(m):
            acc += Gm[r, k] * x[n0 + k]
        if r < nres:
            acc += x[n0 + m + r]
        out_g[f, rim_fl[r] - 3 * f] += acc


@njit(**JIT)
def rim_scatter(fm, rim_fl, Gm, nres, out):
    """out[n0 + k] += Gm[r, k] fm[f, c], out[n0 + m + r] += fm[f, 0] (r < nres): the ring
    flanks' generalized forces on the rim's coordinates (the transpose of rim_kinematics:
    virtual work)."""
    m = Gm.shape[1]
    n0 = out.shape[0] - m - nres
    for r in range(rim_fl.shape[0]):
        f = rim_fl[r] // 3
        v = fm[f, rim_fl[r] - 3 * f]
        if r < nres:
            out[n0 + m + r] += v
        if v == 0.0:
            continue
        for k in range(m):
            out[n0 + k] += Gm[r, k] * v


@njit(**JIT)
def rim_residual_force(x, kres, out):
    """out[w_r] += kres[r] x[w_r]: the residual springs (their stiffness varies with the
    angle, so it is not in the constant K)."""
    nres = kres.shape[0]
    n1 = x.shape[0] - nres
    for r in range(nres):
        out[n1 + r] += kres[r] * x[n1 + r]


@njit(**JIT)
def rim_gather(y, rim_fl, Gm, nres, active, z):
    """z[u] += U^T y's rim share on the rows of loaded ring flanks (u = rim_fl[r])."""
    m = Gm.shape[1]
    n0 = y.shape[0] - m - nres
    for r in range(rim_fl.shape[0]):
        u = rim_fl[r]
        if active[u // 3] == 0:
            continue
        acc = 0.0
        for k in range(m):
            acc += Gm[r, k] * y[n0 + k]
        if r < nres:
            acc += y[n0 + m + r]
        z[u] += acc


@njit(**JIT)
def rim_lhs(Gm, dinv, rim_fl, W, Q, Q0r, kres, wk, skip):
    """The residual coordinates' diagonal of J0^{-1} (1 / (wk kres)), W's rim rows of the
    ring flanks' coupled columns (D^{-1} g) and Q's entries between those columns
    (Q0 + g_r D^{-1} g_s) for the current attachment Gm, on the flanks not skipped (skip[f]:
    out of reach this step, so unloaded: the Woodbury solves never read their columns)."""
    m = Gm.shape[1]
    nres = kres.shape[0]
    n0 = W.shape[0] - m - nres
    nr = rim_fl.shape[0]
    for r in range(nres):
        dinv[m + r] = 1.0 / (wk * kres[r])
    for r in range(nr):
        if skip[rim_fl[r] // 3]:
            continue
        c = rim_fl[r]
        for k in range(m):
            W[n0 + k, c] = Gm[r, k] * dinv[k]
        if r < nres:
            W[n0 + m + r, c] = dinv[m + r]
    for r in range(nr):
        if skip[rim_fl[r] // 3]:
            continue
        for s in range(r + 1):
            if skip[rim_fl[s] // 3]:
                continue
            acc = Q0r[r, s]
            for k in range(m):
                acc += Gm[r, k] * Gm[s, k] * dinv[k]
            if r == s and r < nres:
                acc += dinv[m + r]
            Q[rim_fl[r], rim_fl[s]] = acc
            Q[rim_fl[s], rim_fl[r]] = acc


@njit(**JIT)
def rim_solve_tail(dinv, r, y):
    """y[n0 + k] = r[n0 + k] dinv[k]: J0^{-1}'s diagonal rim block."""
    m = dinv.shape[0]
    n0 = y.shape[0] - m
    for k in range(m):
        y[n0 + k] = r[n0 + k] * dinv[k]


@njit(**JIT)
def rim_rho(rho, rim_fl, Gm, nres, prev_active, active, r):
    """r += U rho's rim share on the rows of ring flanks loaded in either iteration."""
    m = Gm.shape[1]
    n0 = r.shape[0] - m - nres
    for q in range(rim_fl.shape[0]):
        u = rim_fl[q]
        f = u // 3
        if prev_active[f] == 0 and active[f] == 0:
            continue
        v = rho[u]
        for k in range(m):
            r[n0 + k] += Gm[q, k] * v
        if q < nres:
            r[n0 + m + q] += v


# The flexible ring's output data, packed like the model (kernel.pack): real fields
RIM_OUT_REAL = (("react", 2), ("rim_c", 1), ("support_force", 2), ("ur_tab", 2), ("ur_res", 2),
                ("planets", 1), ("keff_s", 1))
# int fields: [number of rim outputs, index of ring.tau, ring.F_x, ring.F_y, power.dissipated];
# the planet of each residual coordinate's flank; per planet its drive ring flank, the index of
# its mesh.rp F_n and k outputs
RIM_OUT_INT = (("isc", 1), ("res_planet", 1), ("keff_flank", 1), ("i_fn", 1), ("i_k", 1))


@njit(**JIT)
def rim_outputs(x, v, phi, g_rim, nres, ob, ol, oi, il, y):
    """The flexible ring's outputs, in place in y (solver.rim_output_names; docs/model.md §5f):
    the housing reaction (ring.tau, ring.F_x, ring.F_y) from the supports' resultant on the
    rim in place of the inert ring body's, the modal damping added to power.dissipated, then at
    the end of y: ring.support[k].F_r, .F_t [N], ring.u_r_at_p[j] [m] (modal and residual
    radial deflection at planet j's angle, carrier angle phi) and ring.k_rp_eff[j] [N/m]
    (planet j's ring mesh in series with the rim: F_n / (F_n / k - d), d the rim's share of
    its drive flank's approach at the zone's weight centroid, from the rim's share g_rim (F, 3)
    of the flank kinematics (rim_kinematics); k where F_n <= 0 or k <= 0)."""
    react = _v2(ob, ol[0])
    rim_c = _v1(ob, ol[1])
    sf = _v2(ob, ol[2])
    ur_tab = _v2(ob, ol[3])
    ur_res = _v2(ob, ol[4])
    planets = _v1(ob, ol[5])
    isc = _v1(oi, il[0])
    res_pl = _v1(oi, il[1])
    keff_f = _v1(oi, il[2])
    i_fn = _v1(oi, il[3])
    i_k = _v1(oi, il[4])
    keff_s = _v1(ob, ol[6])
    m = react.shape[1]
    n0 = x.shape[0] - m - nres
    # housing reaction and modal damping (the ring body's in-plane coordinates carry nothing)
    r0 = 0.0
    r1 = 0.0
    r2 = 0.0
    pd = 0.0
    for k in range(m):
        e = x[n0 + k]
        r0 += react[0, k] * e
        r1 += react[1, k] * e
        r2 += react[2, k] * e
        ed = v[n0 + k]
        pd += rim_c[k] * (ed * ed)
    y[isc[1]] = -r2
    y[isc[2]] = r0
    y[isc[3]] = r1
    y[isc[4]] += pd
    o = y.shape[0] - isc[0]
    ns2 = sf.shape[0]  # (support, F_r / F_t) rows
    for q in range(ns2):
        acc = 0.0
        for k in range(m):
            acc += sf[q, k] * x[n0 + k]
        y[o + q] = acc
    o += ns2
    N = planets.shape[0]
    n_g = ur_tab.shape[0] - 1
    for j in range(N):
        i, c = _grid(phi, planets[j], n_g)
        acc = 0.0
        for k in range(m):
            acc += (ur_tab[i, k] + c * (ur_tab[i + 1, k] - ur_tab[i, k])) * x[n0 + k]
        for r in range(nres):  # the residual deflection of the planet's ring flanks
            if res_pl[r] == j:
                acc += (ur_res[r, i] + c * (ur_res[r, i + 1] - ur_res[r, i])) * x[n0 + m + r]
        y[o + j] = acc
    o += N
    for j in range(N):
        f = keff_f[j]
        d = g_rim[f, 0] + keff_s[j] * g_rim[f, 1]  # at the zone's weight centroid keff_s[j]
        fn = y[i_fn[j]]
        kk = y[i_k[j]]
        y[o + j] = fn / (fn / kk - d) if (fn > 0.0 and kk > 0.0) else kk
