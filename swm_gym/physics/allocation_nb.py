"""Compiled twin of :mod:`swm_gym.physics.allocation`: the exact bounded, damped allocation of
one sample (:func:`bvls_one`, warm-started :func:`bvls_warm`), the redistributed
pseudo-inverse (:func:`redistribute_one`, torque.inverse_torque("redistribute")) and the 3 x 3
helpers they use, as building blocks of the compiled kernels (physics.binding, "Compile
time"), and
:func:`bounded_allocation_batch` for a batch. The method and its proofs are in
:mod:`swm_gym.physics.allocation`'s docstring; the reference is
``scipy.optimize.lsq_linear`` (tests/test_allocation.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "allocation_workspace",
    "bounded_allocation_batch",
    "bvls_one",
    "bvls_warm",
    "min_eig_sym3",
    "redistribute_one",
    "solve_sym3",
]

_EPS = float(np.finfo(np.float64).eps)


@njit(cache=True)
def allocation_workspace(m):
    """Scratch arrays of :func:`bvls_one` for m currents: (iwork, work, small) =
    int64 (2, m), float64 (m, 5), float64 (6, 8). Callable from Python and from numba code
    (allocate once per thread/chunk, reuse for every sample)."""
    return np.empty((2, m), dtype=np.int64), np.empty((m, 5)), np.empty((6, 8))


@njit(cache=True)
def _subspace_min(K, T, lam, u, state, idx, work, small):
    # Minimizer of f over the free currents (state 0), the others held at u: written to
    # work[j, 4] for free j; returns the number n of free currents (their indices in idx[:n]).
    # work[:n, 0:3]: K_F^T, then its Householder QR (R on and above the diagonal, reflectors
    # below with an implicit leading 1); work[:n, 3]: x in the free ordering.
    # small[:3+k, 0:k]: [R^T; lam I], then its QR; small[:, 3]: right side; small[:3, 4]:
    # stage-1 taus; small[:k, 5]: w; small[:3, 6]: r.
    m = K.shape[1]
    for i in range(3):
        small[i, 6] = T[i]
    n = 0
    for j in range(m):
        if state[j] == 0:
            idx[n] = j
            for i in range(3):
                work[n, i] = K[i, j]
            n += 1
        else:
            uj = u[j]
            for i in range(3):
                small[i, 6] -= K[i, j] * uj
    if n == 0:
        return 0
    k = min(n, 3)
    # stage 1: Householder QR of K_F^T (n x 3), LAPACK dlarfg convention
    for c in range(k):
        nrm2 = 0.0
        for i in range(c, n):
            nrm2 += work[i, c] * work[i, c]
        if nrm2 == 0.0:
            small[c, 4] = 0.0  # zero column: identity reflector, R[c, c] = 0
            continue
        a = work[c, c]
        beta = -math.copysign(math.sqrt(nrm2), a)
        tau = (beta - a) / beta
        small[c, 4] = tau
        sc = 1.0 / (a - beta)
        for i in range(c + 1, n):
            work[i, c] *= sc
        work[c, c] = beta
        for cc in range(c + 1, 3):
            s = work[c, cc]
            for i in range(c + 1, n):
                s += work[i, c] * work[i, cc]
            s *= tau
            work[c, cc] -= s
            for i in range(c + 1, n):
                work[i, cc] -= s * work[i, c]
    # stage 2: min |R^T w - r|^2 + lam^2 |w|^2 by QR of [R^T; lam I] ((3 + k) x k)
    rows = 3 + k
    for i in range(rows):
        for c in range(k):
            small[i, c] = 0.0
        small[i, 3] = 0.0
    for c in range(k):
        for i in range(c, 3):
            small[i, c] = work[c, i]
        small[3 + c, c] = lam
    for i in range(3):
        small[i, 3] = small[i, 6]
    for c in range(k):
        nrm2 = 0.0
        for i in range(c, rows):
            nrm2 += small[i, c] * small[i, c]
        a = small[c, c]
        beta = -math.copysign(math.sqrt(nrm2), a)  # |beta| >= lam > 0
        tau = (beta - a) / beta
        sc = 1.0 / (a - beta)
        for i in range(c + 1, rows):
            small[i, c] *= sc
        small[c, c] = beta
        for t in range(c + 1, k + 1):
            cc = t if t < k else 3  # the remaining columns, then the right side
            s = small[c, cc]
            for i in range(c + 1, rows):
                s += small[i, c] * small[i, cc]
            s *= tau
            small[c, cc] -= s
            for i in range(c + 1, rows):
                small[i, cc] -= s * small[i, c]
    for c in range(k - 1, -1, -1):
        s = small[c, 3]
        for cc in range(c + 1, k):
            s -= small[c, cc] * small[cc, 5]
        small[c, 5] = s / small[c, c]
    # stage 3: x = Q [w; 0]
    for i in range(n):
        work[i, 3] = small[i, 5] if i < k else 0.0
    for c in range(k - 1, -1, -1):
        tau = small[c, 4]
        if tau != 0.0:
            s = work[c, 3]
            for i in range(c + 1, n):
                s += work[i, c] * work[i, 3]
            s *= tau
            work[c, 3] -= s
            for i in range(c + 1, n):
                work[i, 3] -= s * work[i, c]
    for i in range(n):
        work[idx[i], 4] = work[i, 3]
    return n


@njit(cache=True)
def bvls_one(K, T, lo, hi, lam, max_iter, u, iwork, work, small):
    """Exact minimizer of |K u - T|^2 + lam^2 |u|^2 subject to lo <= u <= hi (one sample).

    Args:
        K: (3, m) float64 torque matrix (any rank).
        T: (3,) demanded torque.
        lo, hi: (m,) bounds, lo <= hi (lo may be -inf, hi +inf; no NaN).
        lam: damping, > 0.
        max_iter: cap on the subproblem solves (>= 1; :func:`default_max_iter`).
        u: (m,) output, written in place.
        iwork, work, small: scratch, int64 (2, m), float64 (m, 5), float64 (6, 8)
            (:func:`allocation_workspace`); nothing is allocated here.

    Returns:
        (n_iter, converged): subproblem solves used (1 for an interior solution) and whether
        the KKT conditions hold. If not (the cap was hit), u is still feasible and
        f(u) <= f(clip(u0)).

    Inputs are not checked (the caller's job; :func:`bounded_allocation` checks them).
    Compiled once with :data:`swm_gym.physics.binding.FASTMATH` (no fast-math flags) and
    called, not inlined; a build with "ninf" or "fast" flags must not pass infinite bounds.
    """
    m = K.shape[1]
    state = iwork[0]  # 0 free, -1 at lo, +1 at hi
    idx = iwork[1]
    for j in range(m):
        state[j] = 0
    _subspace_min(K, T, lam, u, state, idx, work, small)
    n_iter = 1
    inside = True
    for j in range(m):
        zj = work[j, 4]
        if zj < lo[j]:
            u[j] = lo[j]
            state[j] = -1
            inside = False
        elif zj > hi[j]:
            u[j] = hi[j]
            state[j] = 1
            inside = False
        else:
            u[j] = zj
    if inside:
        return n_iter, True
    return _active_set(K, T, lo, hi, lam, max_iter, u, state, idx, work, small, n_iter)


@njit(cache=True)
def bvls_warm(K, T, lo, hi, lam, max_iter, u, iwork, work, small):
    """:func:`bvls_one` started where a previous call (with the same K, lo, hi and scratch)
    ended: its working set (``iwork[0]``) and its currents (``u``, feasible), for another T.

    The minimizer is unique, and the result is a function of the final working set alone
    (the free currents are that set's subspace minimizer, the others sit at their bounds), so
    a warm start ends with the same currents as a cold one, bit for bit, whenever it ends on
    the same working set (always, but for degenerate data whose multipliers sit within
    rounding of zero); it needs fewer subproblem solves when T moved little (the fixed-point
    iterations of control.feedback.predictive_torque). Returns (n_iter, converged) as
    :func:`bvls_one` (n_iter counts this call's solves).
    """
    return _active_set(K, T, lo, hi, lam, max_iter, u, iwork[0], iwork[1], work, small, 0)


@njit(cache=True)
def min_eig_sym3(A):
    # smallest eigenvalue of a symmetric 3x3 matrix (trigonometric method)
    p1 = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
    q = (A[0, 0] + A[1, 1] + A[2, 2]) / 3.0
    if p1 == 0.0:
        return min(A[0, 0], min(A[1, 1], A[2, 2]))
    p2 = (A[0, 0] - q) ** 2 + (A[1, 1] - q) ** 2 + (A[2, 2] - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (A[0, 0] - q) / p, (A[1, 1] - q) / p, (A[2, 2] - q) / p
    b01, b02, b12 = A[0, 1] / p, A[0, 2] / p, A[1, 2] / p
    r = 0.5 * (
        b00 * (b11 * b22 - b12 * b12)
        - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02)
    )
    r = min(max(r, -1.0), 1.0)
    phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


@njit(cache=True)
def solve_sym3(A, b, y):
    # y = A^-1 b for a symmetric positive-definite 3x3 A by Cholesky (backward stable: A may be
    # nearly singular, regularized by a tiny damping; cofactors would lose ~12 digits there)
    l00 = math.sqrt(A[0, 0])
    l10 = A[1, 0] / l00
    l20 = A[2, 0] / l00
    l11 = math.sqrt(A[1, 1] - l10 * l10)
    l21 = (A[2, 1] - l20 * l10) / l11
    l22 = math.sqrt(A[2, 2] - l20 * l20 - l21 * l21)
    z0 = b[0] / l00
    z1 = (b[1] - l10 * z0) / l11
    z2 = (b[2] - l20 * z0 - l21 * z1) / l22
    y[2] = z2 / l22
    y[1] = (z1 - l21 * y[2]) / l11
    y[0] = (z0 - l10 * y[1] - l20 * y[2]) / l00


@njit(cache=True)
def redistribute_one(K, T, lo, hi, sigma_min, damping, du, free, res, A, y):
    """torque.inverse_torque(method="redistribute") for one sample, in place: du (m,) the
    damped minimum-norm increments for the torque T at K (3, m), those beyond their bound
    lo/hi clipped there and fixed, solved again with the free ones (at most m rounds). The
    damping is damping^2 (1 - (s_min / sigma_min)^2) below sigma_min (s_min: the smallest
    singular value of the free columns), as torque._damped_min_norm. Scratch: free (m,) bool,
    res (3,), A (3, 3), y (3,). The env kernel and the compiled controllers both call this."""
    m = K.shape[1]
    for j in range(m):
        du[j] = 0.0
        free[j] = True
    for _it in range(m):
        for i in range(3):
            res[i] = T[i]
            for j in range(m):
                res[i] -= K[i, j] * du[j]
        for i in range(3):
            for jj in range(3):
                s = 0.0
                for j in range(m):
                    if free[j]:
                        s += K[i, j] * K[jj, j]
                A[i, jj] = s
        smin = math.sqrt(max(min_eig_sym3(A), 0.0))
        ratio = min(max(smin / sigma_min, 0.0), 1.0)
        lam2 = damping * damping * (1.0 - ratio * ratio)
        for i in range(3):
            A[i, i] += lam2
        solve_sym3(A, res, y)
        hit = False
        any_free = False
        for j in range(m):
            if free[j]:
                v = du[j] + K[0, j] * y[0] + K[1, j] * y[1] + K[2, j] * y[2]
                if v < lo[j] or v > hi[j]:
                    free[j] = False
                    hit = True
                    v = min(max(v, lo[j]), hi[j])
                else:
                    any_free = True
                du[j] = v
        if not hit or not any_free:
            break


@njit(cache=True)
def _active_set(K, T, lo, hi, lam, max_iter, u, state, idx, work, small, n_iter):
    # the primal active-set iterations (module doc) from a feasible u whose currents with
    # state != 0 sit at those bounds; n_iter: the solves so far
    m = K.shape[1]
    lam2 = lam * lam
    while n_iter < max_iter:
        n = _subspace_min(K, T, lam, u, state, idx, work, small)
        n_iter += 1
        # step from u_F towards the subspace minimizer until the first bound blocks
        alpha = 1.0
        jb = -1
        side = 0
        for i in range(n):
            j = idx[i]
            zj = work[j, 4]
            if zj < lo[j]:
                a = (lo[j] - u[j]) / (zj - u[j])
                if jb < 0 or a < alpha:
                    alpha, jb, side = a, j, -1
            elif zj > hi[j]:
                a = (hi[j] - u[j]) / (zj - u[j])
                if jb < 0 or a < alpha:
                    alpha, jb, side = a, j, 1
        if jb >= 0:
            for i in range(n):
                j = idx[i]
                v = u[j] + alpha * (work[j, 4] - u[j])
                u[j] = min(max(v, lo[j]), hi[j])
            u[jb] = lo[jb] if side < 0 else hi[jb]
            state[jb] = side
            continue
        for i in range(n):
            u[idx[i]] = work[idx[i], 4]
        # multipliers of the bound currents: g = K^T (K u - T) + lam^2 u; a wrong sign beyond
        # the rounding-error bound of g_j releases the worst one
        r0 = -T[0]
        r1 = -T[1]
        r2 = -T[2]
        a0 = abs(T[0])
        a1 = abs(T[1])
        a2 = abs(T[2])
        for j in range(m):
            uj = u[j]
            r0 += K[0, j] * uj
            r1 += K[1, j] * uj
            r2 += K[2, j] * uj
            a0 += abs(K[0, j] * uj)
            a1 += abs(K[1, j] * uj)
            a2 += abs(K[2, j] * uj)
        worst = 0.0
        jr = -1
        for j in range(m):
            if state[j] == 0 or lo[j] == hi[j]:
                continue
            uj = u[j]
            g = K[0, j] * r0 + K[1, j] * r1 + K[2, j] * r2 + lam2 * uj
            viol = -g if state[j] < 0 else g
            if viol > worst:
                err = abs(K[0, j]) * a0 + abs(K[1, j]) * a1 + abs(K[2, j]) * a2 + lam2 * abs(uj)
                if viol > 4.0 * (m + 3) * _EPS * err:
                    worst = viol
                    jr = j
        if jr < 0:
            return n_iter, True
        state[jr] = 0
    return n_iter, False


@njit(cache=True)
def bounded_allocation_batch(K, T, lo, hi, lam, max_iter, u, converged, n_iter):
    m = K.shape[2]
    iwork, work, small = allocation_workspace(m)
    for b in range(K.shape[0]):
        it, ok = bvls_one(K[b], T[b], lo[b], hi[b], lam, max_iter, u[b], iwork, work, small)
        n_iter[b] = it
        converged[b] = ok
