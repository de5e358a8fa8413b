"""The implicit time step (Newmark / HHT-alpha with Newton on the contact active set) and the
one-call entry point of a communication step (advance_outputs: steps, outputs, K_gamma)."""
import numpy as np
from numba import njit

from .cells import back_flanks_out_of_reach, flank_cells_masked, flank_kinematics, \
    flank_kinematics_masked, pitch_cells, runout_gap
from .contact import contact_forces, scatter_flank_forces
from .fractional import (contact_forces_frac, frac_coefficients, frac_commit, frac_mesh_outputs,
                         frac_state_forces)
from .frames import clearance_forces, rotating_frame_forces
from .jit import JIT
from .linalg import _copy, _csr_matvec, _gather_active, _matvec, woodbury_core, woodbury_inv, \
    woodbury_sym
from .outputs import (assemble_outputs, khbeta_cycle_mean, khbeta_update, kgamma_cycle_mean,
                      kgamma_update, outputs_at)
from .pack import _unpack_int, _unpack_real, _v1
from .rim import (rim_attach, rim_gather, rim_kinematics, rim_lhs, rim_outputs,
                  rim_residual_force, rim_rho, rim_scatter, rim_solve_tail)


@njit(**JIT)
def internal_forces(x, v, K, C, fl_dofs, fl_G, cs, cz, ck, ce, gap, eta, wk, wc,
                    ic, b_off, b_m, b_jd, b_jp, b_k, b_rad, b_cxy, b_ctilt, b_rot_c, b_rot_s,
                    gravity, hload, acc_c, g, gd, fm, S, active, out, cl_on, Bp, kb, cb, pin_e,
                    clr, rim_fl, Gm, kres):
    """All non-inertial forces K x + C v + mesh + rotating-frame terms (+ the planet bearings'
    clearance correction with cl_on); fills the tangent S. A flexible ring (rim_fl not
    empty): the ring flanks attach to the rim's coordinates with Gm and the residual springs
    kres (kernel.rim)."""
    n = x.shape[0]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += K[i, j] * x[j] + C[i, j] * v[j]
        out[i] = acc
    flank_kinematics(x, fl_dofs, fl_G, g)
    flank_kinematics(v, fl_dofs, fl_G, gd)
    rim_on = rim_fl.shape[0] > 0
    nres = kres.shape[0]
    if rim_on:
        no_skip = np.zeros(cs.shape[0], np.bool_)
        rim_kinematics(x, rim_fl, Gm, nres, no_skip, g)
        rim_kinematics(v, rim_fl, Gm, nres, no_skip, gd)
    nact = contact_forces(g, gd, gap, eta, cs, cz, ck, ce, wk, wc,
                          np.zeros(cs.shape[0], np.bool_), fm, S, active, True)
    scatter_flank_forces(fm, fl_dofs, fl_G, out)
    if rim_on:
        rim_scatter(fm, rim_fl, Gm, nres, out)
        rim_residual_force(x, kres, out)
    rotating_frame_forces(x, v, v[ic], acc_c, x[ic], b_off, b_m, b_jd, b_jp, b_k, b_rad,
                          b_cxy, b_ctilt, b_rot_c, b_rot_s, gravity, hload, out)
    if cl_on:
        clearance_forces(x, v, Bp, kb, cb, pin_e, clr, out)
    return nact


@njit(**JIT)
def _mesh_forces(fr_on, g, gd, g_start, gap, eta, cs, cz, ck, ce, wk, wc, skip, fr_p, fr_decay,
                 fr_coef, fr_csum, fr_mu, fm, S, active, tangent, fr_sr, fr_th):
    """The flanks' force moments fm and tangent S: cells with viscous damping
    (contact.contact_forces) or, with fr_on, elastic cells and the fractional element
    (fractional.contact_forces_frac)."""
    if fr_on:
        return contact_forces_frac(g, g_start, gap, cs, cz, ck, ce, wk, skip, fr_p, fr_decay,
                                   fr_coef, fr_csum, fr_mu, fm, S, active, tangent, fr_sr,
                                   fr_th)
    return contact_forces(g, gd, gap, eta, cs, cz, ck, ce, wk, wc, skip, fm, S, active,
                          tangent)


@njit(**JIT)
def newmark_steps(n_steps, h, x, v, a, K, C, J0inv, W, Q, fext_base, fext_k, fext_c,
                  speed_vec, phi_f, w_f0, w_f1, torque_dofs, tau_f0, tau_f1, hl0, hl1,
                  fl_dofs, fl_G, fl_s0, fl_sigma, fl_slo, fl_shi, fl_kappa, fl_z, fl_dz,
                  fl_len, fl_tv, fl_kc, fl_tab_s0, fl_tab_ds, fl_tab_k, fl_tab_e, fl_lead, p_bt,
                  advance, gap, eta, back, reach, ic, b_off, b_m, b_jd, b_jp, b_k, b_rad,
                  b_cxy, b_ctilt, b_rot_c, b_rot_s, gravity, alpha, beta, gamma, max_iter, tol,
                  dof_scale, cs, cz, ck, ce, g, gd, fm, S, active, fprev, stats, Mi, Mj, Mv,
                  Ki, Kj, Kv, Ci, Cj, Cv, gap0, ro_on, ro_rates, ro_coef, pi_on, pi_a, pi_p,
                  pi_idx, cl_on, Bp, kb, cb, pin_e, clr, fr_on, fr_rates, fr_weights, fr_mu,
                  fr_p, rim_fl, rim_th, rim_tab, Gm, dinv, Q0r, rim_ctab, kres):
    """Advance n_steps implicit steps of size h (Newmark / HHT-alpha) in place.

    Fractional mesh element (fr_on, kernel/fractional.py): the mesh cells carry no viscous
    damping (eta = 0) and every flank its Maxwell elements' force moments fr_p (F, N, 3), a
    state advanced with each converged step; without, fr_p is untouched.

    Run-out (ro_on): every step sets gap = gap0 less the run-outs' approach change at the
    predicted carrier angle (cells.runout_gap), as the cells are set there; without, gap is
    gap0 and is left alone. Pitch deviations (pi_on): the cells' deviations get their teeth's
    (cells.pitch_cells); without, that pass is skipped. Planet-bearing clearance (cl_on): the
    bearings stay in K, C (and J0) at full linear stiffness, and the dead zone's difference is an
    internal force (frames.clearance_forces) carried with the rotating-frame terms: a modified
    Newton iteration for it (the iteration matrix is the linear bearing's; docs/errors.md).

    Inputs vary linearly over the call from (w_f0, tau_f0) to (w_f1, tau_f1) (equal values =
    held inputs). Speed-driven flanges: prescribed angle phi_f, the exact integral of the speed,
    connected through shaft springs: force (k phi_f + c w) * speed_vec on the coordinates.
    Torque-driven flanges: torque tau on torque_dofs.

    Newton on the contact active set until the correction is below tol. After an exact Newton
    step the residual only lives in the mesh (rank 3 per flank) and rotating-frame terms, so
    later iterations update it there instead of re-evaluating the dense linear part. Back
    flanks whose largest possible approach (reach) is 10 um short of the backlash are skipped.
    Flexible ring (rim_fl not empty, kernel.rim): every step attaches the ring flanks to the
    rim at the predicted carrier angle (Gm), updates W and Q there, and adds the modal
    coordinates' share to the flank kinematics, forces and solves (J0^{-1}'s modal block is
    the diagonal dinv). Without, none of this runs.
    Returns 0 on success, k > 0 if step k failed to converge, -k if it produced a non-finite
    state (the state is then left at step k-1).
    """
    n = x.shape[0]
    rim_on = rim_fl.shape[0] > 0
    nres = kres.shape[0]
    nd = n - Gm.shape[1] - nres if rim_on else -1  # W's dense rows (the rim's are sparse)
    F = fl_dofs.shape[0]
    xn = np.empty(n)
    vn = np.empty(n)
    an = np.empty(n)
    r = np.empty(n)
    fint = np.empty(n)
    frot = np.zeros(n)
    frot_new = np.zeros(n)
    fext = np.empty(n)
    da = np.empty(n)
    y = np.empty(n)
    z = np.empty(3 * F)
    rho = np.empty(3 * F)
    gda = np.empty((F, 3))
    fm_old = np.empty((F, 3))
    S_old = np.empty((F, 3, 3))
    skip = np.zeros(F, np.bool_)
    no_skip = np.zeros(F, np.bool_)
    ws_A = np.empty((3 * F, 3 * F))
    ws_b = np.empty(3 * F)
    ws_idx = np.empty(F, np.int64)
    ws_piv = np.empty(3 * F, np.int64)
    ws_L = np.empty((F, 3, 3))
    ws_d = np.empty(3 * F)
    prev_active = np.empty(F, np.int64)
    inv_scale = 1.0 / dof_scale  # the convergence tests multiply: no divisions per step
    wk = (1.0 + alpha) * beta * h * h
    wc = (1.0 + alpha) * gamma * h
    bh2 = beta * h * h
    gh = gamma * h
    ns = speed_vec.shape[0]
    w_a = np.empty(ns)
    w_b = np.empty(ns)
    hl = np.empty(hl0.shape[0])
    nfr = fr_rates.shape[0] if fr_on else 0
    fr_decay = np.empty(nfr)
    fr_coef = np.empty(nfr)
    fr_csum = frac_coefficients(fr_rates[:nfr], fr_weights[:nfr], h, fr_decay, fr_coef)
    fr_g0 = np.empty((F, 3))
    fr_sr = np.empty((F, 6))
    fr_th = np.empty(F)
    fr_fm = np.empty((F, 3))
    for step in range(n_steps):
        fa = step / n_steps
        fb = (step + 1.0) / n_steps
        for q in range(hl.shape[0]):  # the carrier load at the end of the step
            hl[q] = hl0[q] + (hl1[q] - hl0[q]) * fb
        for q in range(ns):
            w_a[q] = w_f0[q] + (w_f1[q] - w_f0[q]) * fa
            w_b[q] = w_f0[q] + (w_f1[q] - w_f0[q]) * fb
        for i in range(n):
            xn[i] = x[i]
            vn[i] = v[i]
            an[i] = a[i]
        for q in range(ns):
            phi_f[q] += 0.5 * h * (w_a[q] + w_b[q])
        for i in range(n):
            fext[i] = fext_base[i]
        for q in range(ns):
            val = fext_k[q] * phi_f[q] + fext_c[q] * w_b[q]
            for i in range(n):
                fext[i] += val * speed_vec[q, i]
        for q in range(torque_dofs.shape[0]):
            fext[torque_dofs[q]] += tau_f0[q] + (tau_f1[q] - tau_f0[q]) * fb
        if fr_on:  # the approach at the start of the step: the element's increments from it
            flank_kinematics_masked(x, fl_dofs, fl_G, no_skip, fr_g0)
        # predictor: constant acceleration
        for i in range(n):
            x[i] = xn[i] + h * vn[i] + h * h * 0.5 * an[i]
            v[i] = vn[i] + h * an[i]
        if rim_on:
            rim_attach(x[ic], rim_th, rim_tab, Gm, rim_ctab, kres)
        flank_kinematics_masked(x, fl_dofs, fl_G, no_skip, g)
        if rim_on:
            rim_kinematics(x, rim_fl, Gm, nres, no_skip, g)
        if ro_on:
            runout_gap(x[ic], gap0, ro_rates, ro_coef, gap)
        back_flanks_out_of_reach(g, back, reach, gap, skip)
        if rim_on:  # skipped flanks stay unloaded this step: their W, Q entries are not read
            rim_lhs(Gm, dinv, rim_fl, W, Q, Q0r, kres, wk, skip)
        flank_cells_masked(x[ic], fl_s0, fl_sigma, fl_slo, fl_shi, fl_kappa, fl_z, fl_dz,
                           fl_len, fl_tv, fl_kc, fl_tab_s0, fl_tab_ds, fl_tab_k, fl_tab_e,
                           fl_lead, p_bt, advance, skip, cs, cz, ck, ce)
        if pi_on:
            pitch_cells(x[ic], fl_s0, fl_sigma, fl_kappa, fl_z, fl_tv, p_bt, advance, skip,
                        pi_a, pi_p, pi_idx, cs, ck, ce)
        converged = False
        it = 0
        while it < max_iter:
            if it == 0:
                # full residual at the predictor (sparse K, C, M)
                _csr_matvec(Ki, Kj, Kv, x, fint, 1.0, False)
                _csr_matvec(Ci, Cj, Cv, v, fint, 1.0, True)
                flank_kinematics_masked(v, fl_dofs, fl_G, skip, gd)
                if rim_on:
                    rim_kinematics(v, rim_fl, Gm, nres, skip, gd)
                _mesh_forces(fr_on, g, gd, fr_g0, gap, eta, cs, cz, ck, ce, wk, wc, skip, fr_p,
                             fr_decay, fr_coef, fr_csum, fr_mu, fm, S, active, True, fr_sr, fr_th)
                scatter_flank_forces(fm, fl_dofs, fl_G, fint)
                if rim_on:
                    rim_scatter(fm, rim_fl, Gm, nres, fint)
                    rim_residual_force(x, kres, fint)
                for i in range(n):
                    frot[i] = 0.0
                rotating_frame_forces(x, v, v[ic], a[ic], x[ic], b_off, b_m, b_jd, b_jp, b_k,
                                      b_rad, b_cxy, b_ctilt, b_rot_c, b_rot_s, gravity, hl, frot)
                if cl_on:
                    clearance_forces(x, v, Bp, kb, cb, pin_e, clr, frot)
                _csr_matvec(Mi, Mj, Mv, a, r, 1.0, False)
                for i in range(n):
                    r[i] = -(r[i] + (1.0 + alpha) * (fint[i] + frot[i] - fext[i]) -
                             alpha * fprev[i])
                _matvec(J0inv, r, y)
                if rim_on:
                    rim_solve_tail(dinv, r, y)
                _gather_active(y, fl_dofs, fl_G, active, z)
                if rim_on:
                    rim_gather(y, rim_fl, Gm, nres, active, z)
            else:
                # residual after an exact Newton step: U rho + r_rot (docstring); the flank
                # kinematics are linear, so they follow the correction
                flank_kinematics_masked(da, fl_dofs, fl_G, skip, gda)
                if rim_on:
                    rim_kinematics(da, rim_fl, Gm, nres, skip, gda)
                for f in range(F):
                    if skip[f]:
                        continue
                    for c in range(3):
                        g[f, c] += bh2 * gda[f, c]
                        gd[f, c] += gh * gda[f, c]
                # forces only: the tangent is needed only if this pass has to solve again
                _mesh_forces(fr_on, g, gd, fr_g0, gap, eta, cs, cz, ck, ce, wk, wc, skip, fr_p,
                             fr_decay, fr_coef, fr_csum, fr_mu, fm, S, active, False, fr_sr,
                             fr_th)
                for f in range(F):
                    for c in range(3):
                        acc = (1.0 + alpha) * (fm[f, c] - fm_old[f, c])
                        if not skip[f]:  # (skipped flanks: no gda, no forces, no tangent)
                            for k in range(3):
                                acc -= S_old[f, c, k] * gda[f, k]
                        rho[3 * f + c] = -acc
                for i in range(n):
                    frot_new[i] = 0.0
                rotating_frame_forces(x, v, v[ic], a[ic], x[ic], b_off, b_m, b_jd, b_jp, b_k,
                                      b_rad, b_cxy, b_ctilt, b_rot_c, b_rot_s, gravity, hl, frot_new)
                if cl_on:
                    clearance_forces(x, v, Bp, kb, cb, pin_e, clr, frot_new)
                for i in range(n):
                    r[i] = -(1.0 + alpha) * (frot_new[i] - frot[i])
                    frot[i] = frot_new[i]
                # y = J0^{-1}(U rho + r_rot), z = U^T y; rho vanishes on flanks unloaded in
                # both iterations, z is needed on flanks loaded now
                for f in range(F):
                    if prev_active[f] == 0 and active[f] == 0:
                        continue
                    for i in range(12):
                        r[fl_dofs[f, i]] += fl_G[f, i, 0] * rho[3 * f] + \
                            fl_G[f, i, 1] * rho[3 * f + 1] + fl_G[f, i, 2] * rho[3 * f + 2]
                if rim_on:
                    rim_rho(rho, rim_fl, Gm, nres, prev_active, active, r)
                _matvec(J0inv, r, y)
                if rim_on:
                    rim_solve_tail(dinv, r, y)
                # same active set: the step was exact but for the small rotating-frame (and
                # damping fade-in) terms; J0^{-1} (no mesh stiffness) over-estimates the
                # correction they need, so if even that is below the tolerance we are done
                same = True
                for f in range(F):
                    if active[f] != prev_active[f]:
                        same = False
                        break
                if same:
                    est = 0.0
                    for i in range(n):
                        e = abs(bh2 * y[i]) * inv_scale[i]
                        if e > est:
                            est = e
                    if est < tol:
                        it += 1
                        stats[0] += 1
                        converged = True
                        break
                _mesh_forces(fr_on, g, gd, fr_g0, gap, eta, cs, cz, ck, ce, wk, wc, skip, fr_p,
                             fr_decay, fr_coef, fr_csum, fr_mu, fm, S, active, True, fr_sr, fr_th)
                _gather_active(y, fl_dofs, fl_G, active, z)
                if rim_on:
                    rim_gather(y, rim_fl, Gm, nres, active, z)
            for f in range(F):
                prev_active[f] = active[f]
                for c in range(3):
                    fm_old[f, c] = fm[f, c]
                    for k in range(3):
                        S_old[f, c, k] = S[f, c, k]
            # the cheapest form the tangents allow (see the three docstrings)
            # (W's rim rows: the ring flanks' constant and slope columns only, kernel.rim.rim_lhs)
            if not woodbury_inv(y, z, W, Q, S, active, da, ws_L, ws_A, ws_b, ws_idx, ws_d, nd):
                if not woodbury_sym(y, z, W, Q, S, active, da, ws_L, ws_A, ws_b, ws_idx, ws_d,
                                    nd):
                    woodbury_core(y, z, W, Q, S, active, da, ws_A, ws_b, ws_idx, ws_piv, nd)
            dmax = 0.0
            for i in range(n):
                a[i] += da[i]
                x[i] += bh2 * da[i]
                v[i] += gh * da[i]
                e = abs(bh2 * da[i]) * inv_scale[i]
                if e > dmax:
                    dmax = e
            it += 1
            stats[0] += 1
            if dmax < tol and it > 1:
                converged = True
                break
        acc = 0.0  # finite iff every term is (an overflow to inf also counts as failure)
        for i in range(n):
            acc += x[i] + v[i] + a[i]
        finite = np.isfinite(acc)
        if not finite or not converged:
            for i in range(n):
                x[i] = xn[i]
                v[i] = vn[i]
                a[i] = an[i]
            for q in range(ns):
                phi_f[q] -= 0.5 * h * (w_a[q] + w_b[q])
            return -(step + 1) if not finite else step + 1
        if fr_on:  # the elements' states of the converged step (at its final approach)
            flank_kinematics_masked(x, fl_dofs, fl_G, skip, g)
            frac_commit(g, fr_g0, skip, fr_p, fr_decay, fr_coef, fr_mu, fr_sr, fr_th, fr_fm)
        # HHT needs the converged non-inertial residual of this step for the next one
        if alpha != 0.0:
            internal_forces(x, v, K, C, fl_dofs, fl_G, cs, cz, ck, ce, gap, eta, wk, wc, ic,
                            b_off, b_m, b_jd, b_jp, b_k, b_rad, b_cxy, b_ctilt, b_rot_c,
                            b_rot_s, gravity, hl, a[ic], g, gd, fm, S, active, fint, cl_on,
                            Bp, kb, cb, pin_e, clr, rim_fl, Gm, kres)
            if fr_on:
                scatter_flank_forces(fr_fm, fl_dofs, fl_G, fint)
            for i in range(n):
                fprev[i] = fint[i] - fext[i]
        stats[1] += 1
    return 0


@njit(**JIT)
def advance_outputs(n_steps, h, x, v, a, phi_f, fprev, u0, u1, J0inv, W, Q, rb, rl, ib, il,
                    cs, cz, ck, ce, stats, kg_buf, kg_idx, kg_last, kh_buf, kh_last, record, y,
                    fr_p, rim_fl, rim_th, rim_tab, Gm, dinv, Q0r, rim_ctab, kres, rim_ob,
                    rim_ol, rim_oi, rim_il):
    """n_steps implicit steps (newmark_steps) with inputs u = [w_c, tau_c, w_s, tau_s, F_x,
    F_y, F_z, M_x, M_y] (the last five: the carrier load, housing frame) ramped from u0 to u1,
    then all outputs into y; rb/rl and ib/il are the packed model (REAL_FIELDS,
    INT_FIELDS). With record, the sun-mesh forces enter the K_gamma window and the slice loads
    the K_Hbeta window kh_buf / kh_last (rows aligned with kg_buf; the caller leaves room for a
    row); kpi.K_gamma and the meshes' K_Hbeta are cycle means once the window holds a whole
    mesh cycle, else instantaneous values (n_steps = 0, record False: the outputs of the current
    state). y holds all outputs (solver.output_names): the kernel's, then the 2N x 3 tooth
    stresses, computed in the same outputs pass (stress.stress_from_kinematics). fr_p (F, N,
    3): the fractional mesh elements' states (kernel/fractional.py; N = 0 without them),
    advanced with the steps and transmitted into the mesh outputs (not into the stresses: the
    element acts on the flank, not on its cells). Returns
    newmark_steps' code; on failure the state arrays are restored to their values before the
    call and y is not written. rim_*: the flexible ring (newmark_steps; empty: rigid ring);
    the outputs add the rim's share to the flank kinematics and rates (kernel.rim), with Gm
    at the current carrier angle for n_steps = 0, else as the last step applied it; the rim's
    own outputs (kernel.rim.rim_outputs, packed data rim_ob/rim_ol, rim_oi/rim_il) come last in
    y, after the stresses."""
    (K, C, Mv, Kv, Cv, fext_base, fext_k, fext_c, speed_vec, fl_G, fl_s0, fl_sigma, fl_slo,
     fl_shi, fl_kappa, fl_z, fl_dz, fl_len, fl_kc, fl_tab_s0, fl_tab_ds, fl_tab_k, fl_tab_e,
     gap, eta, reach, b_m, b_jd, b_jp, b_k, b_rad, b_cxy, b_ctilt, b_rot_c, b_rot_s, gravity,
     dof_scale, fl_normal, fl_er, fl_et, fl_hand, sh_tq, sh_k, sh_c, Bp, kb, cb, sup_k, sup_c,
     fl_lead, pin_e, ro_rates, ro_coef, pi_a, pi_p, clr, sc, st_tab_h, st_tab_fa, st_tab_fb,
     st_nf, fr_rates, fr_weights, fr_mu) = _unpack_real(rb, rl)
    (Mi, Mj, Ki, Kj, Ci, Cj, torque_dofs, fl_dofs, tv_i, back_i, b_off, fl_mesh, fl_planet,
     sh_mode, sh_q, sh_dof, sup_off, speed_src, torque_src, pi_idx, isc) = _unpack_int(ib, il)
    p_bt, adv, alpha, beta, gamma, tol, beta_b, ratio, window = (sc[0], sc[1], sc[2], sc[3],
                                                                 sc[4], sc[5], sc[6], sc[7],
                                                                 sc[8])
    ic, max_iter, i_sun, ring_thz = isc[0], isc[1], isc[2], isc[3]
    ro_on = isc[4] != 0
    pi_on = isc[5] != 0
    cl_on = isc[6] != 0
    fr_on = isc[7] != 0
    gap_eff = gap.copy() if ro_on else gap  # the flanks' gaps less the run-out's approach
    tv = tv_i != 0
    back = back_i != 0
    F = fl_dofs.shape[0]
    ns = speed_src.shape[0]
    nt = torque_src.shape[0]
    w0 = np.empty(ns)
    w1 = np.empty(ns)
    for q in range(ns):
        w0[q] = u0[speed_src[q]]
        w1[q] = u1[speed_src[q]]
    t0 = np.empty(nt)
    t1 = np.empty(nt)
    for q in range(nt):
        t0[q] = u0[torque_src[q]]
        t1[q] = u1[torque_src[q]]
    # u[4:9]: the main shaft's load on the carrier (housing frame, about the carrier centre)
    hl0 = np.zeros(5)
    hl1 = np.zeros(5)
    for q in range(min(5, u0.shape[0] - 4)):
        hl0[q] = u0[4 + q]
        hl1[q] = u1[4 + q]
    g = np.empty((F, 3))
    gd = np.empty((F, 3))
    fm = np.empty((F, 3))
    S = np.empty((F, 3, 3))
    active = np.zeros(F, np.int64)
    stats[0] = 0
    stats[1] = 0
    x0 = x.copy()
    v0 = v.copy()
    a0 = a.copy()
    phi0 = phi_f.copy()
    fprev0 = fprev.copy()
    fr_p0 = fr_p.copy() if fr_on else fr_p
    rc = newmark_steps(n_steps, h, x, v, a, K, C, J0inv, W, Q, fext_base, fext_k,
                       fext_c, speed_vec, phi_f, w0, w1, torque_dofs, t0, t1, hl0, hl1,
                       fl_dofs, fl_G,
                       fl_s0, fl_sigma, fl_slo, fl_shi, fl_kappa, fl_z, fl_dz, fl_len, tv,
                       fl_kc, fl_tab_s0, fl_tab_ds, fl_tab_k, fl_tab_e, fl_lead, p_bt, adv,
                       gap_eff, eta, back, reach, ic, b_off, b_m, b_jd, b_jp, b_k, b_rad, b_cxy,
                       b_ctilt, b_rot_c, b_rot_s, gravity, alpha, beta, gamma, max_iter, tol,
                       dof_scale, cs, cz, ck, ce, g, gd, fm, S, active, fprev, stats, Mi, Mj,
                       Mv, Ki, Kj, Kv, Ci, Cj, Cv, gap, ro_on, ro_rates, ro_coef, pi_on, pi_a,
                       pi_p, pi_idx, cl_on, Bp, kb, cb, pin_e, clr, fr_on, fr_rates, fr_weights,
                       fr_mu, fr_p, rim_fl, rim_th, rim_tab, Gm, dinv, Q0r, rim_ctab, kres)
    if rc != 0:  # the call is transactional: back to the state before it
        _copy(x0, x)
        _copy(v0, v)
        _copy(a0, a)
        _copy(phi0, phi_f)
        _copy(fprev0, fprev)
        if fr_on:
            fr_p[:, :, :] = fr_p0
        return rc
    if ro_on and n_steps == 0:  # outputs of the current state: its own carrier angle
        runout_gap(x[ic], gap, ro_rates, ro_coef, gap_eff)
    if rim_fl.shape[0] > 0:
        if n_steps == 0:
            rim_attach(x[ic], rim_th, rim_tab, Gm, rim_ctab, kres)
        # the rim's share of the flank kinematics and their rates (kernel.rim)
        rim_g = np.zeros((2, F, 3))
        no_skip = np.zeros(F, np.bool_)
        rim_kinematics(x, rim_fl, Gm, kres.shape[0], no_skip, rim_g[0])
        rim_kinematics(v, rim_fl, Gm, kres.shape[0], no_skip, rim_g[1])
    else:
        rim_g = np.zeros((2, 0, 3))
    N = Bp.shape[0]
    mo = np.empty((2 * N, 9))
    nz = cs.shape[2]
    slice_load = np.empty((2 * N, nz))
    bo = np.empty(8 + 5 * N + 15 + 1)
    # y: the kernel's outputs (solver.kernel_output_names), then the tooth stresses (2N x 3),
    # then the flexible ring's (none for the rigid ring)
    rim_on = rim_fl.shape[0] > 0
    n_rim = _v1(rim_oi, rim_il[0])[0] if rim_on else 0
    nk = y.shape[0] - 6 * N - n_rim
    yk = y[:nk]
    so = y[nk:nk + 6 * N].reshape((2 * N, 3))
    g_o = np.empty((F, 3))  # the flank kinematics of x, filled by outputs_at
    outputs_at(x, v, phi_f, u1, speed_src, fl_s0, fl_sigma, fl_slo, fl_shi, fl_kappa, fl_z,
               fl_dz, fl_len, tv, fl_kc, fl_tab_s0, fl_tab_ds, fl_tab_k, fl_tab_e, fl_lead,
               p_bt, adv, fl_dofs, fl_G, fl_mesh, back, fl_planet, fl_normal, fl_er, fl_et,
               fl_hand, gap_eff, eta, beta_b, sh_mode, sh_tq, sh_k, sh_c, sh_q, sh_dof, ratio,
               ic, i_sun, ring_thz, Bp, kb, cb, pin_e, clr, sup_off, sup_k, sup_c, reach,
               n_steps > 0, cs, cz, ck, ce, mo, slice_load, bo, yk, pi_on, pi_a, pi_p, pi_idx,
               st_tab_h, st_tab_fa, st_tab_fb, st_nf, so, g_o, rim_g)
    if fr_on:  # the elements' transmitted force in the mesh outputs, their dissipation
        fm_o = np.empty((F, 3))
        diss_fr = frac_state_forces(g_o, gap_eff, cs, cz, ck, ce, fr_p, fr_rates, fr_weights,
                                    fr_mu, fm_o)
        frac_mesh_outputs(fm_o, fl_mesh, fl_planet, back, fl_normal, fl_er, fl_et, fl_hand, N,
                          mo)
        diss_before = yk[nk - 1]
        assemble_outputs(mo, bo, 0.0, yk)
        yk[nk - 1] = diss_before + diss_fr
    if record:
        f_sp = np.empty(N)
        for j in range(N):
            f_sp[j] = mo[j, 0]
        kgamma_update(x[ic], f_sp, kg_buf, kg_idx, kg_last, window)
        khbeta_update(kg_buf, kg_idx, slice_load.ravel(), kh_buf, kh_last)
    if kg_idx[2]:
        shares = np.empty(N)
        yk[nk - 3] = kgamma_cycle_mean(kg_buf, kg_idx, kg_last, window, shares)
        for j in range(N):
            yk[nk - 3 - N + j] = shares[j]
        khbeta_cycle_mean(kg_buf, kg_idx, kh_buf, window, nz, mo.shape[1], yk)
    if rim_on:
        rim_outputs(x, v, x[ic], rim_g[0], kres.shape[0], rim_ob, rim_ol, rim_oi, rim_il, y)
    return 0
