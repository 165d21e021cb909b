"""Exact bounded, damped current allocation (the torque mode's inverse): the method, and the
checked batch entry :func:`bounded_allocation` (the compiled method: physics.allocation_nb).

For one sample, with the torque matrix K (3 x m), a demanded torque T, box bounds
lo <= u <= hi (lo_j <= hi_j; lo_j may be -inf and hi_j +inf) and a damping lam > 0:

    min_u  f(u) = |K u - T|^2 + lam^2 |u|^2     s.t.  lo <= u <= hi.               (P)

(P) is ``scipy.optimize.lsq_linear(A, b, bounds=(lo, hi))`` on A = [K; lam I], b = [T; 0].

Uniqueness: the Hessian of f is 2 (K^T K + lam^2 I), whose eigenvalues are >= 2 lam^2 > 0 for
every K (rank-deficient ones included), so f is strictly convex; the box is closed, convex and
nonempty, so (P) has exactly one minimizer u*.

KKT conditions (necessary and sufficient: convex objective, linear constraints): with the half
gradient g(u) = K^T (K u - T) + lam^2 u, a feasible u is u* if and only if, for every j,

    g_j = 0 if lo_j < u_j < hi_j,   g_j >= 0 if u_j = lo_j < hi_j,   g_j <= 0 if u_j = hi_j > lo_j

(nothing if lo_j = hi_j); |g_j| is the multiplier of the active bound.

Interior case: without bounds the minimizer is u0 = (K^T K + lam^2 I)^-1 K^T T
= K^T (K K^T + lam^2 I)^-1 T (push-through identity), the damped minimum-norm solution; when
lo <= u0 <= hi it is u*, and it is returned after one solve.

Never worse than clipping: clip(u0, lo, hi) is feasible, so f(u*) <= f(clip(u0)). The method
below starts at clip(u0) and never increases f, so this also holds for a run stopped at the
iteration cap. It does not follow that the torque error is smaller: u* may trade torque error
for current norm, by at most |K u* - T|^2 <= |K c - T|^2 + lam^2 (|c|^2 - |u*|^2), c = clip(u0).

Method: primal active set for the strictly convex box QP (Nocedal & Wright, alg. 16.3).
Working set W: currents held at a bound; F: the free ones. Each iteration minimizes f over
the free currents with the bound ones held (r = T - K_W u_W):

    x_F = argmin |K_F x - r|^2 + lam^2 |x|^2 = K_F^T (K_F K_F^T + lam^2 I)^-1 r,

then steps from u_F towards x_F until a bound blocks (that current joins W) or, if x_F is
feasible, moves there and releases the bound current whose multiplier has the wrong sign most
(g_j < 0 at lo, > 0 at hi; beyond the rounding-error bound of g_j), or stops when none has
(KKT holds). Currents with lo_j = hi_j are never released. Between two subspace minimizers
there are at most m blocking steps (each adds a current to W), and f strictly decreases from
one subspace minimizer to the next (after a release the step is a descent direction along
which the released current moves into the box), so no working set recurs and the method
terminates finitely. Zero-length steps, which could cycle, need a free current sitting exactly
at its bound at a subspace minimizer (degenerate data); a hard iteration cap guards against
them. The start is u0, then clip(u0) with the clipped currents in W (as lsq_linear's BVLS).

The subproblem uses that K has only 3 rows, but not through a Cholesky factorization of the
3 x 3 matrix K_F K_F^T + lam^2 I: at saturation the remaining torque r usually has a
component the free currents cannot produce, that matrix then has condition number up to
|K|^2 / lam^2 (~1e9 for lam = 1e-4), and u loses up to ~6 digits (measured: 2e-6 A errors).
Instead (backward stable on the augmented system, like lsq_linear): Householder QR
K_F^T = Q [R; 0] (R is k x 3, k = min(|F|, 3); Q is kept as reflectors, never formed), so
with w = Q^T x, K_F x = R^T w_(1:k) and |x| = |w| (the rest of w is 0 at the optimum); the
k-unknown damped problem min |R^T w - r|^2 + lam^2 |w|^2 is solved by QR of the (3 + k) x k
matrix [R^T; lam I] (diagonal of its R >= lam > 0, never singular), and x = Q [w; 0]. Cost per
iteration about 40 |F| + 150 flops.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from swm_gym.physics.allocation_nb import bounded_allocation_batch

__all__ = ["AllocationResult", "bounded_allocation", "default_max_iter"]


def default_max_iter(m: int) -> int:
    """Default cap on the subproblem solves of allocation_nb.bvls_one for m currents: 4 m + 10."""
    return 4 * m + 10


class AllocationResult(NamedTuple):
    """:func:`bounded_allocation` with ``return_info=True``.

    Attributes:
        u: (B, m) currents, lo <= u <= hi.
        converged: (B,) bool, KKT conditions met (False only at the iteration cap).
        n_iter: (B,) int64, subproblem solves (1: interior solution).
    """

    u: np.ndarray
    converged: np.ndarray
    n_iter: np.ndarray


def _as_float_array(name: str, x, shape: tuple[int, ...] | None, ndim: int) -> np.ndarray:
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a real float array: {e}") from None
    if a.ndim != ndim or (shape is not None and a.shape != shape):
        want = "(B, 3, m)" if shape is None else str(shape)
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


def bounded_allocation(
    K, T, lo, hi, lam: float, *, max_iter: int | None = None, return_info: bool = False
) -> np.ndarray | AllocationResult:
    """Exact minimizer of |K u - T|^2 + lam^2 |u|^2 s.t. lo <= u <= hi for each sample.

    Batched front end of allocation_nb.bvls_one (see the module docstring for the math).

    Args:
        K: (B, 3, m) torque matrices.
        T: (B, 3) demanded torques.
        lo, hi: (B, m) bounds with lo <= hi; lo may be -inf and hi +inf (unbounded).
        lam: damping, finite and > 0.
        max_iter: cap on the subproblem solves per sample (default 4 m + 10).
        return_info: also return the per-sample converged flags and iteration counts.

    Returns:
        u (B, m), or :class:`AllocationResult` if ``return_info``.

    Raises:
        ValueError: wrong shapes, non-finite K or T, NaN bounds, lo = +inf or hi = -inf,
            lo > hi, lam not finite and > 0, max_iter < 1.
    """
    K = _as_float_array("K", K, None, 3)
    B, rows, m = K.shape
    if rows != 3 or m < 1:
        raise ValueError(f"K must have shape (B, 3, m) with m >= 1, got {K.shape}")
    T = _as_float_array("T", T, (B, 3), 2)
    lo = _as_float_array("lo", lo, (B, m), 2)
    hi = _as_float_array("hi", hi, (B, m), 2)
    if not np.all(np.isfinite(K)):
        raise ValueError(f"K contains non-finite values (samples {_first_bad(~np.isfinite(K))})")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"T contains non-finite values (samples {_first_bad(~np.isfinite(T))})")
    for name, a, bad_inf in (("lo", lo, np.inf), ("hi", hi, -np.inf)):
        if np.any(np.isnan(a)):
            raise ValueError(f"{name} contains NaN (samples {_first_bad(np.isnan(a))})")
        if np.any(a == bad_inf):
            raise ValueError(
                f"{name} contains {bad_inf} (no feasible current; samples "
                f"{_first_bad(a == bad_inf)})"
            )
    if np.any(lo > hi):
        raise ValueError(f"bounds: lo > hi (samples {_first_bad(lo > hi)})")
    try:
        lam = float(lam)
    except (TypeError, ValueError):
        raise ValueError(f"lam must be a finite float > 0, got {lam!r}") from None
    if not (math.isfinite(lam) and lam > 0.0):
        raise ValueError(f"lam must be a finite float > 0, got {lam!r}")
    if max_iter is None:
        max_iter = default_max_iter(m)
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    u = np.empty((B, m))
    converged = np.empty(B, dtype=np.bool_)
    n_iter = np.empty(B, dtype=np.int64)
    if B:
        bounded_allocation_batch(K, T, lo, hi, lam, int(max_iter), u, converged, n_iter)
    if return_info:
        return AllocationResult(u=u, converged=converged, n_iter=n_iter)
    return u


def _first_bad(mask: np.ndarray, n: int = 5) -> str:
    bad = np.flatnonzero(np.any(mask.reshape(mask.shape[0], -1), axis=1))
    s = ", ".join(str(int(b)) for b in bad[:n])
    return s + (", ..." if bad.size > n else "")
