"""Linear algebra of the step: the Woodbury solves of the mesh's rank-3 updates per loaded
flank (inverse, Cholesky and pivoted-LU forms), the small factorisations they use, and sparse
and dense matrix-vector products."""
import numpy as np
from numba import njit

from .jit import JIT


@njit(**JIT)
def _lu_solve(A, b, m, piv):
    """Solve A x = b in place (x -> b) for the leading m x m block, partial pivoting."""
    for k in range(m):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, m):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(m):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
        d = A[k, k]
        for i in range(k + 1, m):
            l = A[i, k] / d
            if l != 0.0:
                A[i, k] = l
                for j in range(k + 1, m):
                    A[i, j] -= l * A[k, j]
                b[i] -= l * b[k]
    for k in range(m - 1, -1, -1):
        acc = b[k]
        for j in range(k + 1, m):
            acc -= A[k, j] * b[j]
        b[k] = acc / A[k, k]


@njit(**JIT)
def woodbury_core(y, z, W, Q, S, active, out, ws_A, ws_b, ws_idx, ws_piv, nd=-1):
    """out = y - W_A (I + S_A Q_AA)^{-1} S_A z_A  (Woodbury, active flanks only).

    With y = J0^{-1} r and z = U^T J0^{-1} r this is (J0 + U S U^T)^{-1} r. W's rows from nd
    on (nd < 0: none) are nonzero in the flanks' constant and slope columns only
    (_subtract_low_rank).
    """
    n = y.shape[0]
    F = S.shape[0]
    na = 0
    for f in range(F):
        if active[f] > 0:
            ws_idx[na] = f
            na += 1
    if na == 0:
        for i in range(n):
            out[i] = y[i]
        return
    m = 3 * na
    for a in range(na):
        fa = ws_idx[a]
        for ra in range(3):
            acc = 0.0
            for k in range(3):
                acc += S[fa, ra, k] * z[3 * fa + k]
            ws_b[3 * a + ra] = acc
            for b in range(na):
                fb = ws_idx[b]
                for cb in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += S[fa, ra, k] * Q[3 * fa + k, 3 * fb + cb]
                    ws_A[3 * a + ra, 3 * b + cb] = acc
            ws_A[3 * a + ra, 3 * a + ra] += 1.0
    _lu_solve(ws_A, ws_b, m, ws_piv)
    _subtract_low_rank(y, W, ws_idx, na, ws_b, out, nd)


@njit(**JIT)
def _subtract_low_rank(y, W, idx, na, u, out, nd):
    """out = y - sum over loaded flanks a of W[:, 3 idx[a] : +3] u[3 a : +3]. Rows from nd on
    (nd < 0: none) have W entries in the flanks' constant and slope columns (3 idx[a] + 0, 1)
    only: the flexible ring's coordinates (kernel.rim.rim_lhs), so the zero products with
    the z columns are not formed."""
    n = y.shape[0]
    n1 = n if nd < 0 else nd
    for i in range(n1):
        acc = y[i]
        for a in range(na):
            fa = idx[a]
            for c in range(3):
                acc -= W[i, 3 * fa + c] * u[3 * a + c]
        out[i] = acc
    for i in range(n1, n):
        acc = y[i]
        for a in range(na):
            c = 3 * idx[a]
            acc -= W[i, c] * u[3 * a] + W[i, c + 1] * u[3 * a + 1]
        out[i] = acc


@njit(**JIT)
def _csr_matvec(indptr, indices, data, x, out, scale, accumulate):
    """out (+)= scale * A x for A in CSR form."""
    n = indptr.shape[0] - 1
    for i in range(n):
        acc = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            acc += data[p] * x[indices[p]]
        if accumulate:
            out[i] += scale * acc
        else:
            out[i] = scale * acc


@njit(**JIT)
def _matvec(A, x, out):
    """out = A x (dense). Reassociation lets LLVM vectorise the row sums; no NaN/Inf
    assumptions are made, so non-finite states are still detected."""
    n = A.shape[0]
    m = A.shape[1]
    for i in range(n):
        acc = 0.0
        for j in range(m):
            acc += A[i, j] * x[j]
        out[i] = acc


@njit(**JIT)
def _gather_active(y, fl_dofs, fl_G, active, out):
    """out[3f:3f+3] = G_f^T y on loaded flanks (= U^T y; U is sparse, 12 rows per flank)."""
    F = fl_dofs.shape[0]
    for f in range(F):
        if active[f] == 0:
            continue
        for c in range(3):
            acc = 0.0
            for i in range(12):
                acc += fl_G[f, i, c] * y[fl_dofs[f, i]]
            out[3 * f + c] = acc


@njit(**JIT)
def _chol3(S, L):
    """L L^T = S for a symmetric positive semi-definite 3 x 3 S (a pivot that rounding leaves
    at or below 1e-12 of its diagonal gets a zero column). False if S is indefinite."""
    for i in range(3):
        for j in range(3):
            L[i, j] = 0.0
    for j in range(3):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if d <= 1e-12 * abs(S[j, j]):
            if d < -1e-9 * abs(S[j, j]) - 1e-300:
                return False
            continue
        ljj = np.sqrt(d)
        L[j, j] = ljj
        for i in range(j + 1, 3):
            acc = S[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / ljj
    return True


@njit(**JIT)
def _cholesky_solve(A, b, m, inv_d):
    """Solve A x = b (x -> b) for the leading m x m block of a symmetric positive definite A,
    given by its lower triangle, which is overwritten by the Cholesky factor (its diagonal by
    1 / diagonal in inv_d: one division per column instead of one per element)."""
    for j in range(m):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        inv = 1.0 / np.sqrt(d)
        inv_d[j] = inv
        for i in range(j + 1, m):
            acc = A[i, j]
            for k in range(j):
                acc -= A[i, k] * A[j, k]
            A[i, j] = acc * inv
    for i in range(m):
        acc = b[i]
        for k in range(i):
            acc -= A[i, k] * b[k]
        b[i] = acc * inv_d[i]
    for i in range(m - 1, -1, -1):
        acc = b[i]
        for k in range(i + 1, m):
            acc -= A[k, i] * b[k]
        b[i] = acc * inv_d[i]


@njit(**JIT)
def _inv3_spd(S, out):
    """out = S^{-1} for a symmetric 3 x 3 S (cofactors). False (out undefined) unless S is
    positive definite and well conditioned: det S > 1e-6 S00 S11 S22 (Hadamard: det <= the
    product of the diagonal, with equality for a diagonal S)."""
    a = S[0, 0]
    b = S[0, 1]
    c = S[0, 2]
    d = S[1, 1]
    e = S[1, 2]
    f = S[2, 2]
    c00 = d * f - e * e
    c01 = c * e - b * f
    c02 = b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not (a > 0.0 and d > 0.0 and f > 0.0 and det > 1e-6 * (a * d * f)):
        return False
    inv = 1.0 / det
    out[0, 0] = c00 * inv
    out[0, 1] = c01 * inv
    out[0, 2] = c02 * inv
    out[1, 1] = (a * f - c * c) * inv
    out[1, 2] = (b * c - a * e) * inv
    out[2, 2] = (a * d - b * b) * inv
    out[1, 0] = out[0, 1]
    out[2, 0] = out[0, 2]
    out[2, 1] = out[1, 2]
    return True


@njit(**JIT)
def _flank_factors(S, active, out, idx, inverse):
    """For each loaded flank a (active > 0, in order): S^{-1} (inverse) or the Cholesky factor
    L of S into out[a], the flank into idx[a]. Returns their number, or -1 if a tangent does
    not admit that factor (inverse: not positive definite and well conditioned; Cholesky:
    indefinite)."""
    na = 0
    for f in range(S.shape[0]):
        if active[f] > 0:
            ok = _inv3_spd(S[f], out[na]) if inverse else _chol3(S[f], out[na])
            if not ok:
                return -1
            idx[na] = f
            na += 1
    return na


@njit(**JIT)
def woodbury_inv(y, z, W, Q, S, active, out, ws_Si, ws_A, ws_b, ws_idx, ws_d, nd=-1):
    """As woodbury_core, in the form for positive definite flank tangents (the usual case: a
    loaded helical flank has cells spread along and across its contact lines):
    out = y - W_A (S_A^{-1} + Q_AA)^{-1} z_A. The capacitance matrix is Q_AA plus the inverse
    tangents on its diagonal blocks, so it needs no block products (woodbury_sym: two 3 x 3
    products per block); symmetric positive definite, solved by Cholesky. False (nothing
    written) if a tangent is singular or ill conditioned (few loaded cells, spur teeth): then
    use woodbury_sym."""
    na = _flank_factors(S, active, ws_Si, ws_idx, True)
    if na < 0:
        return False
    if na == 0:
        _copy(y, out)
        return True
    m = 3 * na
    for a in range(na):
        fa = ws_idx[a]
        for b in range(a + 1):
            fb = ws_idx[b]
            for r in range(3):
                for c in range(3):
                    ws_A[3 * a + r, 3 * b + c] = Q[3 * fa + r, 3 * fb + c]
        for r in range(3):
            for c in range(3):
                ws_A[3 * a + r, 3 * a + c] += ws_Si[a, r, c]
            ws_b[3 * a + r] = z[3 * fa + r]
    _cholesky_solve(ws_A, ws_b, m, ws_d)
    _subtract_low_rank(y, W, ws_idx, na, ws_b, out, nd)
    return True


@njit(**JIT)
def woodbury_sym(y, z, W, Q, S, active, out, ws_L, ws_A, ws_b, ws_idx, ws_d, nd=-1):
    """As woodbury_core, in the symmetric form for positive semi-definite flank tangents:
    with S_f = L_f L_f^T, out = y - W L (I + L^T Q L)^{-1} L^T z; the capacitance matrix is
    symmetric positive definite (eigenvalues >= 1), so a Cholesky factorisation of half the
    cost of a pivoted LU serves. False (nothing written) if a tangent is indefinite
    (damping fade-in of a fast-separating cell): then use woodbury_core."""
    na = _flank_factors(S, active, ws_L, ws_idx, False)
    if na < 0:
        return False
    if na == 0:
        _copy(y, out)
        return True
    m = 3 * na
    T = np.empty((3, 3))
    for a in range(na):
        fa = ws_idx[a]
        La = ws_L[a]
        for b in range(a + 1):
            fb = ws_idx[b]
            Lb = ws_L[b]
            # T = Q_ab L_b, then block (a, b) = L_a^T T  (L lower triangular)
            # fixed trip counts (the zeros above the diagonal of L are multiplied too) so that
            # LLVM unrolls these 3 x 3 products completely
            for r in range(3):
                for c in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += Q[3 * fa + r, 3 * fb + k] * Lb[k, c]
                    T[r, c] = acc
            for r in range(3):
                for c in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += La[k, r] * T[k, c]
                    ws_A[3 * a + r, 3 * b + c] = acc
        for r in range(3):
            acc = 0.0
            for k in range(3):
                acc += La[k, r] * z[3 * fa + k]
            ws_b[3 * a + r] = acc
            ws_A[3 * a + r, 3 * a + r] += 1.0
    _cholesky_solve(ws_A, ws_b, m, ws_d)
    # u = L w per flank, out = y - W_A u
    u = np.empty(m)
    for a in range(na):
        La = ws_L[a]
        for r in range(3):
            acc = 0.0
            for k in range(3):
                acc += La[r, k] * ws_b[3 * a + k]
            u[3 * a + r] = acc
    _subtract_low_rank(y, W, ws_idx, na, u, out, nd)
    return True


@njit(**JIT)
def _copy(src, dst):
    """dst[:] = src for equal lengths (a loop: slice assignment compiles a shape-error path
    that cost seconds of compile time)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]
