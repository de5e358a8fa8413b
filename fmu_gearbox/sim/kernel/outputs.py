"""Outputs of a state: per-mesh forces, stiffness and load distribution, flange, bearing and
support outputs, their assembly into the output vector, and the cycle-mean K_gamma (a ring
buffer of the sun-mesh forces' running integrals over the carrier angle)."""
import numpy as np
from numba import njit

from .cells import (back_flanks_out_of_reach, flank_cells_masked, flank_kinematics, _interp,
                    pitch_cells)
from .contact import NO_LOAD, _cell_force
from .frames import bearing_dead_zone
from .jit import JIT
from .stress import stress_from_kinematics


@njit(**JIT)
def mesh_outputs(g, gd, fl_mesh, fl_back, fl_planet, fl_normal, fl_er, fl_et,
                 fl_hand_sign, cs, cz, ck, ce, gap, eta, tab_k, tab_s0, tab_ds, beta_b,
                 kappa, p_bt, n_planets, out, slice_load, diss):
    """Per physical mesh m = mesh_type * N + j: [F_n, F_t, F_r, F_a, k, dte, pairs, K_Hb, w_max]
    from the flanks' approach g and its rate gd (F, 3) (cells.flank_kinematics).

    F_n is signed (drive flank +, back flank -); components of the force on the planet in its
    carrier-fixed frame are signed so that drive-flank load is positive (F_r separating).
    pairs: physical tooth pairs with a loaded cell, both flanks: the cells of one tooth pair lie
    on one contact line, s - kappa z = const (a multiple of p_bt apart from the next pair's).
    K_Hb here is the instantaneous max / mean of the slice loads; slice_load (2N, n_slices)
    receives those loads [N] for the cycle mean (advance_outputs).
    """
    F = g.shape[0]
    npair = cs.shape[1]
    nz = cs.shape[2]
    nm = 2 * n_planets
    for i in range(out.shape[0]):
        for c in range(out.shape[1]):
            out[i, c] = 0.0
    for i in range(nm):
        for s_i in range(nz):
            slice_load[i, s_i] = 0.0
    teeth = np.empty(npair * nz, np.int64)
    inv_p = 1.0 / p_bt
    cb = np.cos(beta_b)
    for f in range(F):
        m = fl_mesh[f] * n_planets + fl_planet[f]
        ftot = 0.0
        inv_ds = 1.0 / tab_ds[f]
        n_teeth = 0
        u_ref = 0.0
        for p in range(npair):
            for s_i in range(nz):
                k = ck[f, p, s_i]
                if k <= 0.0:
                    continue
                s = cs[f, p, s_i]
                zz = cz[f, p, s_i]
                d = g[f, 0] + g[f, 1] * s + g[f, 2] * zz - ce[f, p, s_i] - gap[f]
                if d <= 0.0:
                    continue
                dd = gd[f, 0] + gd[f, 1] * s + gd[f, 2] * zz
                fi, dfd, dfdd = _cell_force(k, d, dd, eta[f])
                if fi <= 0.0:
                    continue
                ftot += fi
                diss[0] += dfdd * dd * dd
                out[m, 4] += k
                slice_load[m, s_i] += fi
                # which tooth pair: its contact line's position relative to the first one
                u = s - kappa[f] * zz
                if n_teeth == 0:
                    u_ref = u
                t = np.int64(np.floor((u - u_ref) * inv_p + 0.5))
                new = True
                for q in range(n_teeth):
                    if teeth[q] == t:
                        new = False
                if new:
                    teeth[n_teeth] = t
                    n_teeth += 1
                # line load: force per contact-line length; length = k / k'(s)
                kp = _interp(tab_k, f, tab_s0[f], inv_ds, s)
                if kp > 0.0:
                    w = fi * kp / k
                    if w > out[m, 8]:
                        out[m, 8] = w
        out[m, 6] += n_teeth
        sgn = -1.0 if fl_back[f] else 1.0
        out[m, 0] += sgn * ftot
        # force on the planet: ftot * n; components in the planet frame
        fr = ftot * (fl_normal[f, 0] * fl_er[f, 0] + fl_normal[f, 1] * fl_er[f, 1])
        ft = ftot * (fl_normal[f, 0] * fl_et[f, 0] + fl_normal[f, 1] * fl_et[f, 1])
        fa = ftot * fl_normal[f, 2]
        if fl_mesh[f] == 0:
            out[m, 2] += fr
        else:
            out[m, 2] -= fr
        out[m, 1] -= ft
        out[m, 3] += fl_hand_sign[f] * fa
        if not fl_back[f]:
            out[m, 5] = g[f, 0] / cb
    for m in range(nm):
        tot = 0.0
        mx = 0.0
        for s_i in range(nz):
            tot += slice_load[m, s_i]
            if slice_load[m, s_i] > mx:
                mx = slice_load[m, s_i]
        out[m, 7] = mx / (tot / nz) if tot > NO_LOAD else 0.0


@njit(**JIT)
def body_outputs(x, v, phi_f, w_speed, sh_mode, sh_tq, sh_k, sh_c, sh_q, sh_dof, ratio, i_phi,
                 i_sun, ring_thz, Bp, kb, cb, pin_e, clr, sup_off, sup_k, sup_c, out):
    """Flange, bearing and support outputs and the non-mesh dissipated power.

    Planet bearings: force -(k (B q - e) + c B q') with e = pin_e[j], the rest offset (pin
    errors and carrier run-out; zeros for the ideal set); with a radial clearance clr[j] > 0
    the radial plane's force is the dead zone's (frames.bearing_dead_zone).

    out = [carrier w, tau, sun w, tau, ring tau, phi_c, omega_c, omega_sun,
           planet bearings (F_r F_t F_a M_r M_t) x N, sun (F_x F_y F_a M_x M_y),
           carrier (same), ring (F_x F_y F_a M_x M_y), dissipated power]. Forces are those of the
    bearing/support on the body; housing supports damp absolute velocities.
    """
    n = x.shape[0]
    phi = x[i_phi]
    om = v[i_phi]
    diss = 0.0
    for k in range(2):
        tw = 0.0
        rt = 0.0
        for i in range(n):
            tw += sh_tq[k, i] * x[i]
            rt += sh_tq[k, i] * v[i]
        if sh_mode[k] == 1:
            q = sh_q[k]
            w = w_speed[q]
            tw += phi_f[q]
            rt += w
        elif sh_mode[k] == 2:
            w = v[sh_dof[k]]
        else:
            w = om if k == 0 else ratio * om + v[i_sun]
            tw = 0.0
            rt = 0.0
        out[2 * k] = w
        out[2 * k + 1] = sh_k[k] * tw + sh_c[k] * rt
        diss += sh_c[k] * rt * rt
    out[4] = -(sup_k[1, 5] * x[ring_thz] + sup_c[1, 5] * v[ring_thz])
    out[5] = phi
    out[6] = om
    out[7] = ratio * om + v[i_sun]
    o = 8
    N = Bp.shape[0]
    for j in range(N):
        for r in range(6):
            d = 0.0
            dv = 0.0
            for i in range(n):
                d += Bp[j, r, i] * x[i]
                dv += Bp[j, r, i] * v[i]
            f = -(kb[j, r] * d + cb[j, r] * dv)
            if pin_e[j, r] != 0.0:  # (a branch: the errorless outputs stay bit for bit)
                f += kb[j, r] * pin_e[j, r]
            if r < 5:
                out[o + r] = f
            diss += cb[j, r] * dv * dv
        if clr[j] > 0.0:  # the radial plane's force and damping are the dead zone's
            fr, ft, _, _, fade = bearing_dead_zone(x, v, Bp[j], kb[j, 0], cb[j, 0], cb[j, 1],
                                                   pin_e[j, 0], pin_e[j, 1], clr[j])
            out[o] = fr
            out[o + 1] = ft
            for r in range(2):
                dv = 0.0
                for i in range(n):
                    dv += Bp[j, r, i] * v[i]
                diss -= (1.0 - fade) * cb[j, r] * dv * dv
        o += 5
    c = np.cos(phi)
    s = np.sin(phi)
    du = np.empty(6)
    f = np.empty(6)
    # order of the outputs: sun, carrier, ring (supports stored sun, ring, carrier)
    for bi in (0, 2, 1):
        b0 = sup_off[bi]
        u = x[b0:b0 + 6]
        for r in range(6):
            du[r] = v[b0 + r]
        du[0] -= om * u[1]
        du[1] += om * u[0]
        du[3] -= om * u[4]
        du[4] += om * u[3]
        if bi == 2:
            du[5] = 0.0  # the carrier's rotation is the rigid coordinate
        for r in range(6):
            f[r] = -(sup_k[bi, r] * u[r] + sup_c[bi, r] * du[r])
            diss += sup_c[bi, r] * du[r] * du[r]
        out[o] = c * f[0] - s * f[1]
        out[o + 1] = s * f[0] + c * f[1]
        out[o + 2] = f[2]
        out[o + 3] = c * f[3] - s * f[4]
        out[o + 4] = s * f[3] + c * f[4]
        o += 5
    out[o] = diss


@njit(**JIT)
def kgamma_update(phi, f_sp, buf, idx, last, window):
    """Record the planets' sun-mesh forces f_sp at carrier angle phi for the cycle-mean K_gamma.

    buf rows [phi, running integrals of f_sp over phi] from row idx[0] to idx[1] - 1 (the caller
    leaves room for one more row); idx[2] = 1 once last holds the previous forces. A carrier
    that stands or turns back restarts the window; rows older than one window (carrier angle
    2 pi / z_r) are dropped but one, which the interpolation at the window start needs.
    """
    n = f_sp.shape[0]
    if idx[2] == 0 or idx[1] == idx[0] or phi - buf[idx[1] - 1, 0] <= 0.0:
        buf[0, 0] = phi
        for j in range(n):
            buf[0, 1 + j] = 0.0
        idx[0] = 0
        idx[1] = 1
    else:
        e = idx[1]
        dphi = phi - buf[e - 1, 0]
        buf[e, 0] = phi
        for j in range(n):
            buf[e, 1 + j] = buf[e - 1, 1 + j] + 0.5 * (f_sp[j] + last[j]) * dphi
        idx[1] = e + 1
        start = phi - window
        while idx[1] - idx[0] > 2 and buf[idx[0] + 1, 0] <= start:
            idx[0] += 1
    for j in range(n):
        last[j] = f_sp[j]
    idx[2] = 1


@njit(**JIT)
def kgamma_cycle_mean(buf, idx, last, window, shares):
    """K_gamma from the sun-mesh forces averaged over the last mesh cycle (trapezoid in
    carrier angle); from the last forces until a full cycle has been seen. The planets' load
    shares (cycle mean / mean over the planets) into shares."""
    n = last.shape[0]
    s = idx[0]
    e = idx[1]
    mean = np.empty(n)
    start = buf[e - 1, 0] - window
    if e - s < 3 or buf[s, 0] > start:
        for j in range(n):
            mean[j] = last[j]
    else:
        w = (start - buf[s, 0]) / (buf[s + 1, 0] - buf[s, 0])
        for j in range(n):
            c0 = buf[s, 1 + j]
            mean[j] = (buf[e - 1, 1 + j] - (c0 + w * (buf[s + 1, 1 + j] - c0))) / window
    _shares(mean, shares)
    return _kgamma(mean)


@njit(**JIT)
def _shares(f, out):
    """out[j] = f[j] / mean of f (0 without load); signed forces give positive shares."""
    avg = 0.0
    for j in range(f.shape[0]):
        avg += f[j]
    avg /= f.shape[0]
    for j in range(f.shape[0]):
        out[j] = f[j] / avg if abs(avg) > NO_LOAD else 0.0


@njit(**JIT)
def khbeta_update(kg_buf, idx, loads, buf, last):
    """Record the slice loads of every mesh (2N x n_slices, flattened) for the cycle-mean
    K_Hbeta, on the rows kgamma_update has just written: buf row r holds the running integrals
    over the carrier angle kg_buf[r, 0]. Call it after kgamma_update, with its idx: a restarted
    window (idx[1] = 1) restarts these integrals too. A buffer of its own, so that K_gamma's
    functions and arrays are those of the model without K_Hbeta (bit-identical K_gamma)."""
    n = loads.shape[0]
    e = idx[1] - 1
    if e == 0:
        for j in range(n):
            buf[0, j] = 0.0
    else:
        dphi = kg_buf[e, 0] - kg_buf[e - 1, 0]
        for j in range(n):
            buf[e, j] = buf[e - 1, j] + 0.5 * (loads[j] + last[j]) * dphi
    for j in range(n):
        last[j] = loads[j]


@njit(**JIT)
def khbeta_cycle_mean(kg_buf, idx, buf, window, n_slices, n_fields, y):
    """Each mesh's K_Hbeta output in y (mesh m's fields at 8 + m n_fields, K_Hbeta the eighth)
    as ISO 6336-1 defines the face load factor: the largest slice load averaged over the last
    mesh cycle (trapezoid in carrier angle, the window of kgamma_cycle_mean) divided by their
    face mean. Until a full cycle has been seen y keeps the instantaneous value."""
    s = idx[0]
    e = idx[1]
    start = kg_buf[e - 1, 0] - window
    if e - s < 3 or kg_buf[s, 0] > start:
        return
    w = (start - kg_buf[s, 0]) / (kg_buf[s + 1, 0] - kg_buf[s, 0])
    n_mesh = buf.shape[1] // n_slices
    for m in range(n_mesh):
        tot = 0.0
        mx = 0.0
        for s_i in range(n_slices):
            j = m * n_slices + s_i
            c0 = buf[s, j]
            v = (buf[e - 1, j] - (c0 + w * (buf[s + 1, j] - c0))) / window
            tot += v
            mx = max(mx, v)
        y[8 + m * n_fields + 7] = mx / (tot / n_slices) if tot > NO_LOAD else 0.0


@njit(**JIT)
def _kgamma(f):
    """max / mean of the planets' forces (0 without load)."""
    avg = 0.0
    mx = f[0]
    for j in range(f.shape[0]):
        avg += f[j]
        mx = max(mx, f[j])
    avg /= f.shape[0]
    return mx / avg if avg > NO_LOAD else 0.0


@njit(**JIT)
def assemble_outputs(mo, bo, diss, y):
    """Output vector (solver.output_names) from mesh outputs mo (2N, fields), body outputs bo
    and the mesh dissipation; kpi.load_share[j] and kpi.K_gamma (cycle means) are left at the
    instantaneous values."""
    N = mo.shape[0] // 2
    nf = mo.shape[1]
    k = 0
    for i in range(8):
        y[k] = bo[i]
        k += 1
    for m in range(2 * N):
        for c in range(nf):
            y[k] = mo[m, c]
            k += 1
    for i in range(8, bo.shape[0] - 1):
        y[k] = bo[i]
        k += 1
    sh = np.empty(N)
    _shares(mo[:N, 0], sh)
    for j in range(N):
        y[k] = sh[j]
        k += 1
    kg = _kgamma(mo[:N, 0])
    y[k] = kg
    y[k + 1] = kg
    y[k + 2] = bo[bo.shape[0] - 1] + diss


@njit(**JIT)
def outputs_at(x, v, phi_f, u, speed_src, fl_s0, fl_sigma, fl_slo, fl_shi, fl_kappa, fl_z,
               fl_dz, fl_len, fl_tv, fl_kc, fl_tab_s0, fl_tab_ds, fl_tab_k, fl_tab_e, fl_lead,
               p_bt, advance, fl_dofs, fl_G, fl_mesh, fl_back, fl_planet, fl_normal, fl_er, fl_et,
               fl_hand, gap, eta, beta_b, sh_mode, sh_tq, sh_k, sh_c, sh_q, sh_dof, ratio, ic,
               i_sun, ring_thz, Bp, kb, cb, pin_e, clr, sup_off, sup_k, sup_c, reach, cells_given,
               cs, cz, ck, ce, mo, slice_load, bo, y, pi_on, pi_a, pi_p, pi_idx, st_tab_h,
               st_tab_fa, st_tab_fb, st_nf, so, g, rim_g):
    """All outputs at state (x, v, phi_f) with inputs u = [w_c, tau_c, w_s, tau_s]: cells at
    the carrier angle (unless cells_given: then those of the step that produced the state,
    i.e. the forces the integrator applied), mesh and body outputs, assembled into y (see
    assemble_outputs); the slice loads of every mesh into slice_load; the tooth stresses
    (stress.stress_from_kinematics, tables st_*) into so (2N, 3); the flank kinematics of x
    into g (F, 3), with rim_g[0] (the flexible ring's share: kernel.rim) added, and rim_g[1]
    to their rates (rim_g (2, 0, 3): a rigid ring, nothing added). gap: the flanks'
    backlash, less the run-out's approach change at this carrier angle (cells.runout_gap),
    for the mesh outputs and the stresses alike; pi_on: add the pitch deviations to the
    cells (cells.pitch_cells)."""
    F = fl_dofs.shape[0]
    # the flank kinematics once, for the cells' skip test, the mesh outputs and the stresses;
    # g (F, 3) is the caller's, which reuses it (the fractional elements' approach)
    gd = np.empty((F, 3))
    flank_kinematics(x, fl_dofs, fl_G, g)
    flank_kinematics(v, fl_dofs, fl_G, gd)
    if rim_g.shape[1] > 0:
        for f in range(F):
            for c in range(3):
                g[f, c] += rim_g[0, f, c]
                gd[f, c] += rim_g[1, f, c]
    if not cells_given:
        skip = np.empty(F, np.bool_)
        back_flanks_out_of_reach(g, fl_back, reach, gap, skip)
        flank_cells_masked(x[ic], fl_s0, fl_sigma, fl_slo, fl_shi, fl_kappa, fl_z, fl_dz,
                           fl_len, fl_tv, fl_kc, fl_tab_s0, fl_tab_ds, fl_tab_k, fl_tab_e,
                           fl_lead, p_bt, advance, skip, cs, cz, ck, ce)
        if pi_on:
            pitch_cells(x[ic], fl_s0, fl_sigma, fl_kappa, fl_z, fl_tv, p_bt, advance, skip,
                        pi_a, pi_p, pi_idx, cs, ck, ce)
    diss = np.zeros(1)
    mesh_outputs(g, gd, fl_mesh, fl_back, fl_planet, fl_normal, fl_er, fl_et,
                 fl_hand, cs, cz, ck, ce, gap, eta, fl_tab_k, fl_tab_s0, fl_tab_ds, beta_b,
                 fl_kappa, p_bt, mo.shape[0] // 2, mo, slice_load, diss)
    stress_from_kinematics(g, gd, fl_mesh, fl_back, fl_planet, cs, cz, ck, ce, gap, eta,
                           fl_tab_k, fl_tab_s0, fl_tab_ds, st_tab_h, st_tab_fa, st_tab_fb, st_nf,
                           mo.shape[0] // 2, so)
    w = np.empty(speed_src.shape[0])
    for q in range(speed_src.shape[0]):
        w[q] = u[speed_src[q]]
    body_outputs(x, v, phi_f, w, sh_mode, sh_tq, sh_k, sh_c, sh_q, sh_dof, ratio, ic, i_sun,
                 ring_thz, Bp, kb, cb, pin_e, clr, sup_off, sup_k, sup_c, bo)
    assemble_outputs(mo, bo, diss[0], y)
