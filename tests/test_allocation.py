"""swm_gym.physics.allocation: the exact bounded, damped current allocation.

Reference: scipy.optimize.lsq_linear (BVLS) on the augmented system [K; lam I] u ~ [T; 0].
Its stopping test is an absolute one on the gradient (``optimality < tol``), and for small
torques the gradient of this problem is ~lam^2 |u| ~ 1e-11, so tol=1e-12 stops it early (we
saw 5e-5 A differences, with a larger objective and a KKT violation of 5e-13 on scipy's side);
tol=1e-15 is used here.

Run with ``-s`` to see the reported counts (saturated cases, comparison with the redistributed
pseudo-inverse).
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy.optimize import lsq_linear

from swm_gym.physics.allocation import bounded_allocation, default_max_iter
from swm_gym.physics.allocation_nb import allocation_workspace, bvls_one
from swm_gym.physics.binding import FASTMATH
from swm_gym.physics.torque import DAMPING, SIGMA_MIN, _redistribute

N_CASES = 400
LAMS = (1e-4, 1e-2)


def _cases(rng, n, m=10, with_kind=False):
    """Random K (normal * 1.5, the motor's magnitudes), torques with norms log-uniform in
    [0.01, 20] N m (far beyond reachable at the top), and three kinds of bounds: the env's
    increments lo = -1 - s, hi = 1 - s, s in {-1, 1}^m (half of the cases), general random
    lo < hi, and symmetric [-w, w] (where small torques are interior)."""
    K = rng.normal(size=(n, 3, m)) * 1.5
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    T = d * np.exp(rng.uniform(np.log(0.01), np.log(20.0), size=(n, 1)))
    s = rng.choice([-1.0, 1.0], size=(n, m))
    lo, hi = -1.0 - s, 1.0 - s
    kind = rng.choice(3, size=n, p=[0.5, 0.25, 0.25])
    a = rng.uniform(-2.0, 0.5, size=(n, m))
    w = rng.uniform(0.1, 3.0, size=(n, m))
    g = kind == 1
    lo[g], hi[g] = a[g], a[g] + w[g]
    g = kind == 2
    lo[g], hi[g] = -w[g], w[g]
    return (K, T, lo, hi, kind) if with_kind else (K, T, lo, hi)


def _min_norm(K, T, lam):
    """Damped minimum-norm solution K^T (K K^T + lam^2 I)^-1 T, batched."""
    A = K @ np.swapaxes(K, 1, 2) + lam**2 * np.eye(3)
    return np.einsum("bji,bj->bi", K, np.linalg.solve(A, T[..., None])[..., 0])


def _objective(K, T, u, lam):
    r = np.einsum("bij,bj->bi", K, u) - T
    return np.sum(r * r, axis=1) + lam**2 * np.sum(u * u, axis=1)


def _residual(K, T, u):
    return np.linalg.norm(np.einsum("bij,bj->bi", K, u) - T, axis=1)


def _scipy(K, T, lo, hi, lam):
    m = K.shape[2]
    out = np.empty((K.shape[0], m))
    for b in range(K.shape[0]):
        A = np.vstack([K[b], lam * np.eye(m)])
        rhs = np.concatenate([T[b], np.zeros(m)])
        res = lsq_linear(A, rhs, bounds=(lo[b], hi[b]), method="bvls", tol=1e-15, max_iter=200)
        assert res.status > 0, f"lsq_linear did not converge on case {b}"
        out[b] = res.x
    return out


def _kkt_violation(K, T, u, lo, hi, lam):
    """Largest violation of the KKT sign conditions of the half gradient, per case."""
    g = np.einsum("bij,bi->bj", K, np.einsum("bij,bj->bi", K, u) - T) + lam**2 * u
    v = np.where(u == lo, np.maximum(-g, 0.0), np.where(u == hi, np.maximum(g, 0.0), np.abs(g)))
    v = np.where(lo == hi, 0.0, v)
    return v.max(axis=1)


@pytest.fixture(scope="module", params=LAMS, ids=[f"lam={x:g}" for x in LAMS])
def solved(request):
    lam = request.param
    rng = np.random.default_rng(20071111 + int(1e6 * lam))
    K, T, lo, hi, kind = _cases(rng, N_CASES, with_kind=True)
    res = bounded_allocation(K, T, lo, hi, lam, return_info=True)
    return lam, K, T, lo, hi, res, kind


def test_matches_lsq_linear(solved):
    lam, K, T, lo, hi, res, _kind = solved
    ref = _scipy(K, T, lo, hi, lam)
    err = np.max(np.abs(res.u - ref), axis=1)
    u0 = _min_norm(K, T, lam)
    saturated = np.any((u0 < lo) | (u0 > hi), axis=1)
    # (the damping alone leaves a relative residual ~lam^2 / s_3^2 <= 1e-4)
    unreachable = _residual(K, T, ref) > 1e-3 * np.linalg.norm(T, axis=1)
    print(
        f"\nlam={lam:g}: {N_CASES} cases, {saturated.sum()} saturated (min-norm solution out of "
        f"bounds), {unreachable.sum()} with the torque unreachable; max |u - lsq_linear| = "
        f"{err.max():.2e}; iterations mean {res.n_iter.mean():.2f}, max {res.n_iter.max()}"
    )
    assert res.converged.all()
    assert err.max() <= 1e-9, np.argsort(err)[-5:]
    assert saturated.mean() >= 0.5 and unreachable.mean() >= 0.1  # not vacuous
    assert (~saturated).sum() >= 20  # the interior path is exercised too
    assert np.all(res.n_iter[~saturated] == 1)


def test_kkt_and_feasibility(solved):
    lam, K, T, lo, hi, res, _kind = solved
    assert np.all((res.u >= lo) & (res.u <= hi))
    assert _kkt_violation(K, T, res.u, lo, hi, lam).max() <= 1e-9
    # and the check is not vacuous: plenty of currents at a bound, some strictly inside
    at_bound = (res.u == lo) | (res.u == hi)
    assert 0.2 < at_bound.mean() < 0.9


def test_never_worse_than_clipping(solved):
    lam, K, T, lo, hi, res, _kind = solved
    c = np.clip(_min_norm(K, T, lam), lo, hi)
    f_exact, f_clip = _objective(K, T, res.u, lam), _objective(K, T, c, lam)
    assert np.all(f_exact <= f_clip + 1e-12)
    # the torque error alone: u* may trade it for current norm (lam^2 |u|^2), by at most
    # |K u* - T|^2 <= |K c - T|^2 + lam^2 (|c|^2 - |u*|^2) (asserted: always true). The plain
    # comparison (exact residual <= clipped + 1e-9 where the clipped one is > 1e-6) is not a
    # theorem, but holds on these cases (the trade-off is ~lam^2 |u|^2 / residual, below 1e-9
    # unless the clipped residual is tiny); it is asserted on these seeded cases too
    r_exact, r_clip = _residual(K, T, res.u), _residual(K, T, c)
    bound = r_clip**2 + lam**2 * (np.sum(c * c, axis=1) - np.sum(res.u**2, axis=1))
    assert np.all(r_exact**2 <= bound + 1e-12)
    relevant = r_clip > 1e-6
    worse = relevant & (r_exact > r_clip + 1e-9)
    better = relevant & (r_exact < 0.99 * r_clip)
    print(
        f"\nlam={lam:g}: clipped residual > 1e-6 in {relevant.sum()} cases; exact residual "
        f"smaller by > 1% in {better.sum()}, larger (by <= {np.max(r_exact - r_clip):.1e} N m, "
        f"the norm trade-off) in {worse.sum()}"
    )
    assert better.sum() >= 0.5 * relevant.sum()
    assert worse.sum() == 0


def test_vs_redistribute(solved):
    lam, K, T, lo, hi, res, kind = solved
    u_r = np.stack(
        [_redistribute(K[b], T[b], lo[b], hi[b], SIGMA_MIN, DAMPING) for b in range(len(K))]
    )
    f_exact, f_r = _objective(K, T, res.u, lam), _objective(K, T, u_r, lam)
    assert np.all(f_exact <= f_r + 1e-12)  # exact is never worse
    r_exact, r_r = _residual(K, T, res.u), _residual(K, T, u_r)
    worse_f = f_r > 1.01 * f_exact
    worse_r = r_r > 1.01 * r_exact + 1e-6
    for k, name in enumerate(("env (lo, hi = -1 - s, 1 - s)", "general lo < hi", "[-w, w]")):
        g = kind == k
        print(
            f"\nlam={lam:g}, bounds {name}: redistribute's objective > 1% worse than exact in "
            f"{worse_f[g].sum()} of {g.sum()} cases, its torque residual > 1% (+1e-6 N m) worse "
            f"in {worse_r[g].sum()}; worst residual excess {np.max(r_r[g] - r_exact[g]):.3f} N m"
        )


def test_interior_equals_closed_form():
    rng = np.random.default_rng(1)
    n, m = 200, 10
    K = rng.normal(size=(n, 3, m)) * 1.5
    T = rng.normal(size=(n, 3)) * 0.05
    lo, hi = np.full((n, m), -3.0), np.full((n, m), 3.0)
    for lam in LAMS:
        u0 = _min_norm(K, T, lam)
        assert np.all((u0 > lo) & (u0 < hi))
        res = bounded_allocation(K, T, lo, hi, lam, return_info=True)
        assert np.max(np.abs(res.u - u0)) <= 1e-12
        assert np.all(res.n_iter == 1) and res.converged.all()
        # unbounded (infinite bounds) too, at any torque
        big = T * 1e3
        u = bounded_allocation(K, big, np.full((n, m), -np.inf), np.full((n, m), np.inf), lam)
        assert np.max(np.abs(u - _min_norm(K, big, lam))) <= 1e-12 * 1e3


def test_half_infinite_bounds_match_lsq_linear():
    rng = np.random.default_rng(2)
    K, T, lo, hi = _cases(rng, 60)
    lo[:, ::2] = -np.inf
    hi[:, 1::3] = np.inf
    for lam in LAMS:
        u = bounded_allocation(K, T, lo, hi, lam)
        assert np.max(np.abs(u - _scipy(K, T, lo, hi, lam))) <= 1e-9
        assert _kkt_violation(K, T, u, lo, hi, lam).max() <= 1e-9


def _conditioned_tol(K, T, u, lam):
    """Per-case tolerance for comparing two backward-stable float64 solutions: 1e-9, plus the
    forward error that rounding alone causes when K is (numerically) rank deficient.

    Then a free set with more currents than rank(K) leaves the damped problem's smallest
    singular value at sigma = sqrt(s_3^2 + lam^2) while the torque residual res (the part K
    cannot produce) is O(1), and least squares amplifies rounding by eps (s_1 / sigma)^2 res
    / s_1 (~5e-7 A for lam = 1e-4, s_1 = 5, res = 1 N m): there, neither this solver nor
    lsq_linear is within 1e-9 of the exact solution of the rounded data (checked against an
    extended-precision solve on the same active set: both off by up to ~1e-6), and both meet
    the KKT conditions to ~1e-14 with equal objectives. For full-rank K (the motor's) the
    extra term is negligible and the tolerance is 1e-9.
    """
    s = np.linalg.svd(K, compute_uv=False)
    s1 = np.maximum(s[:, 0], 1e-300)
    sigma2 = s[:, -1] ** 2 + lam**2
    res = _residual(K, T, u)
    return 1e-9 + 10.0 * np.finfo(float).eps * s1 / sigma2 * res


def _assert_matches(K, T, lo, hi, lam, u):
    """u agrees with lsq_linear (to :func:`_conditioned_tol`), with the same objective, and
    meets the KKT conditions."""
    ref = _scipy(K, T, lo, hi, lam)
    err = np.max(np.abs(u - ref), axis=1)
    assert np.all(err <= _conditioned_tol(K, T, u, lam)), np.argsort(err)[-5:]
    f, f_ref = _objective(K, T, u, lam), _objective(K, T, ref, lam)
    assert np.all(f <= f_ref + 1e-12 * (1.0 + f_ref))
    assert _kkt_violation(K, T, u, lo, hi, lam).max() <= 1e-9


def _rank_deficient(rng, n, m):
    K = rng.normal(size=(n, 3, m)) * 1.5
    q = n // 4
    K[:q, 2] = 0.0  # one zero row (rank 2)
    K[q : 2 * q, 1] = K[q : 2 * q, 0]  # two identical rows (rank 2)
    K[2 * q : 3 * q] = rng.normal(size=(q, 3, 1)) * rng.normal(size=(q, 1, m))  # rank 1
    K[3 * q :, 2] = 0.7 * K[3 * q :, 0] - 1.3 * K[3 * q :, 1]  # dependent rows (rank 2)
    K[-1] = 0.0  # rank 0
    return K


def test_rank_deficient_K_matches_lsq_linear():
    rng = np.random.default_rng(3)
    n, m = 200, 10
    K = _rank_deficient(rng, n, m)
    _, T, lo, hi = _cases(rng, n, m)
    for lam in LAMS:
        res = bounded_allocation(K, T, lo, hi, lam, return_info=True)
        assert res.converged.all()
        _assert_matches(K, T, lo, hi, lam, res.u)
        # exactly zero rows decouple exactly: no loss there
        q = n // 4
        assert np.max(np.abs(res.u[:q] - _scipy(K[:q], T[:q], lo[:q], hi[:q], lam))) <= 1e-8
        # interior rank-deficient case: the damped minimum-norm solution (lstsq on the
        # augmented system; the closed form's 3x3 solve itself loses digits here)
        wide = np.full((n, m), 1e3)
        Ts = T * 1e-3
        res = bounded_allocation(K, Ts, -wide, wide, lam, return_info=True)
        assert np.all(res.n_iter == 1)
        ref = np.stack(
            [
                np.linalg.lstsq(np.vstack([K[b], lam * np.eye(m)]), np.r_[Ts[b], np.zeros(m)])[0]
                for b in range(n)
            ]
        )
        err = np.max(np.abs(res.u - ref), axis=1)
        assert np.all(err <= _conditioned_tol(K, Ts, res.u, lam))


@pytest.mark.parametrize("m", [1, 2, 3, 6, 14])
def test_other_m(m):
    rng = np.random.default_rng(100 + m)
    K, T, lo, hi = _cases(rng, 150, m)
    K[:20] = _rank_deficient(rng, 20, m)
    for lam in LAMS:
        res = bounded_allocation(K, T, lo, hi, lam, return_info=True)
        assert res.u.shape == (150, m) and res.converged.all()
        assert res.n_iter.max() <= default_max_iter(m)
        _assert_matches(K, T, lo, hi, lam, res.u)
        full = slice(20, None)  # full-rank K: 1e-9 flat
        ref = _scipy(K[full], T[full], lo[full], hi[full], lam)
        assert np.max(np.abs(res.u[full] - ref)) <= 1e-9


def test_equal_bounds_hold_the_current():
    rng = np.random.default_rng(4)
    K, T, lo, hi = _cases(rng, 100)
    hi[:, 3] = lo[:, 3]
    lam = 1e-4
    u = bounded_allocation(K, T, lo, hi, lam)
    assert np.all(u[:, 3] == lo[:, 3])
    assert _kkt_violation(K, T, u, lo, hi, lam).max() <= 1e-9
    # the same as the problem on the other currents with the torque of current 3 removed
    keep = np.r_[0:3, 4:10]
    ref = _scipy(K[:, :, keep], T - K[:, :, 3] * lo[:, 3:4], lo[:, keep], hi[:, keep], lam)
    assert np.max(np.abs(u[:, keep] - ref)) <= 1e-9


def test_iteration_cap_is_still_no_worse_than_clipping():
    rng = np.random.default_rng(5)
    K, T, lo, hi = _cases(rng, 300)
    lam = 1e-4
    c = np.clip(_min_norm(K, T, lam), lo, hi)
    res1 = bounded_allocation(K, T, lo, hi, lam, max_iter=1, return_info=True)
    sat = ~res1.converged
    assert sat.sum() > 100
    assert np.max(np.abs(res1.u - c)) <= 1e-12  # one solve: the clipped min-norm solution
    f_prev = _objective(K, T, res1.u, lam)
    for it in (2, 3, 5):
        res = bounded_allocation(K, T, lo, hi, lam, max_iter=it, return_info=True)
        assert np.all((res.u >= lo) & (res.u <= hi))
        f = _objective(K, T, res.u, lam)
        assert np.all(f <= f_prev + 1e-12)  # monotone in the cap
        f_prev = f
    full = bounded_allocation(K, T, lo, hi, lam, return_info=True)
    assert full.converged.all()
    assert np.all(full.n_iter[res1.converged] == 1)


@njit(cache=True, fastmath=FASTMATH)
def _caller(K, T, lo, hi, lam, u, n_iter):
    # the intended use: bvls_one inlined in another kernel (fastmath as the task kernel)
    iwork, work, small = allocation_workspace(K.shape[2])
    for b in range(K.shape[0]):
        it, ok = bvls_one(
            K[b], T[b], lo[b], hi[b], lam, 4 * K.shape[2] + 10, u[b], iwork, work, small
        )
        n_iter[b] = it if ok else -it


def test_inlined_in_a_fastmath_kernel():
    rng = np.random.default_rng(6)
    K, T, lo, hi = _cases(rng, 200)
    lam = 1e-4
    u = np.empty((200, 10))
    n_iter = np.empty(200, dtype=np.int64)
    _caller(K, T, lo, hi, lam, u, n_iter)
    assert np.all(n_iter > 0)
    assert np.max(np.abs(u - bounded_allocation(K, T, lo, hi, lam))) <= 1e-9
    assert np.max(np.abs(u - _scipy(K, T, lo, hi, lam))) <= 1e-9


def test_bvls_one_from_python():
    rng = np.random.default_rng(8)
    K, T, lo, hi = _cases(rng, 20)
    lam = 1e-4
    ref = bounded_allocation(K, T, lo, hi, lam, return_info=True)
    iwork, work, small = allocation_workspace(10)
    assert iwork.shape == (2, 10) and work.shape == (10, 5) and small.shape == (6, 8)
    u = np.empty(10)
    for b in range(20):
        it, ok = bvls_one(K[b], T[b], lo[b], hi[b], lam, 50, u, iwork, work, small)
        assert ok and it == ref.n_iter[b]
        assert np.array_equal(u, ref.u[b])


def _good(B=4, m=10):
    rng = np.random.default_rng(7)
    K = rng.normal(size=(B, 3, m))
    T = rng.normal(size=(B, 3))
    return K, T, -np.ones((B, m)), np.ones((B, m))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda a: {**a, "K": a["K"][0]}, r"K must have shape \(B, 3, m\)"),
        (lambda a: {**a, "K": a["K"][:, :2]}, r"K must have shape \(B, 3, m\)"),
        (lambda a: {**a, "T": a["T"][:, :2]}, r"T must have shape \(4, 3\)"),
        (lambda a: {**a, "T": a["T"][:3]}, r"T must have shape \(4, 3\)"),
        (lambda a: {**a, "lo": a["lo"][:, :9]}, r"lo must have shape \(4, 10\)"),
        (lambda a: {**a, "hi": a["hi"][0]}, r"hi must have shape \(4, 10\)"),
        (lambda a: {**a, "K": np.where(a["ix"], np.nan, a["K"])}, "K contains non-finite"),
        (lambda a: {**a, "K": np.where(a["ix"], np.inf, a["K"])}, "K contains non-finite"),
        (lambda a: {**a, "T": _put(a["T"], (1, 2), np.inf)}, r"T contains non-finite.*\b1\b"),
        (lambda a: {**a, "lo": _put(a["lo"], (2, 0), np.nan)}, r"lo contains NaN.*\b2\b"),
        (lambda a: {**a, "hi": _put(a["hi"], (0, 0), np.nan)}, "hi contains NaN"),
        (lambda a: {**a, "lo": _put(a["lo"], (0, 0), np.inf)}, "lo contains inf"),
        (lambda a: {**a, "hi": _put(a["hi"], (0, 0), -np.inf)}, "hi contains -inf"),
        (lambda a: {**a, "lo": _put(a["lo"], (3, 5), 1.5)}, r"lo > hi \(samples 3\)"),
        (lambda a: {**a, "lam": 0.0}, "lam must be a finite float > 0"),
        (lambda a: {**a, "lam": -1e-4}, "lam must be a finite float > 0"),
        (lambda a: {**a, "lam": np.nan}, "lam must be a finite float > 0"),
        (lambda a: {**a, "lam": "x"}, "lam must be a finite float > 0"),
        (lambda a: {**a, "max_iter": 0}, "max_iter must be an integer >= 1"),
        (lambda a: {**a, "T": [["a", "b", "c"]] * 4}, "T must be a real float array"),
    ],
)
def test_bad_input(change, match):
    K, T, lo, hi = _good()
    ix = np.zeros(K.shape, dtype=bool)
    ix[1, 0, 3] = True
    a = change({"K": K, "T": T, "lo": lo, "hi": hi, "lam": 1e-4, "max_iter": None, "ix": ix})
    a.pop("ix")
    with pytest.raises(ValueError, match=match):
        bounded_allocation(a.pop("K"), a.pop("T"), a.pop("lo"), a.pop("hi"), a.pop("lam"), **a)


def _put(x, where, v):
    x = np.array(x, dtype=float)
    x[where] = v
    return x


def test_empty_batch_and_lists():
    K, T, lo, hi = _good()
    assert bounded_allocation(K[:0], T[:0], lo[:0], hi[:0], 1e-4).shape == (0, 10)
    u = bounded_allocation(K.tolist(), T.tolist(), lo.tolist(), hi.tolist(), 1e-4)
    assert np.array_equal(u, bounded_allocation(K, T, lo, hi, 1e-4))
