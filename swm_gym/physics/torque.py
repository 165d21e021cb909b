"""Torque model (eqs. 5-7, 12): torque matrix K(R), forward and inverse torque, stiffness.

T_stator = K(R) u, K = [K_1 ... K_ms] (3 x m_s), with (eq. 6b in the cheap form)

    K_j = -s_j x sum_k g(c_jk) r_k,   r_k = R x_k,   c_jk = s_j . r_k,

where g is :meth:`swm_gym.torque_curve.TorqueCurve.g`. The torque is conservative for fixed
currents: T = -dU/d(theta) with U = -sum_j u_j sum_k G(c_jk), G' = g (docs/model.md), so the
magnetic stiffness -dT/d(theta) is symmetric.

All functions are batch-first: R (B, 3, 3), u (B, m_s), torques (B, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swm_gym.physics.allocation import bounded_allocation
from swm_gym.physics.geometry import (
    matrix_to_quat,
    quat_multiply,
    quat_to_matrix,
    rot_x,
    rot_y,
    rot_z,
)
from swm_gym.physics.switching import row_detent_angles, switching_rows
from swm_gym.physics.torque_curve import TorqueCurve

__all__ = [
    "InverseResult",
    "find_equilibrium",
    "forward_torque",
    "inverse_torque",
    "magnetic_stiffness",
    "static_deflection_over_rows",
    "torque_matrix",
]


def torque_matrix(
    R: np.ndarray, stator_axes: np.ndarray, rotor_axes: np.ndarray, curve: TorqueCurve
) -> np.ndarray:
    """Torque matrix K(R) of eq. 6, stator frame.

    Args:
        R: rotor-to-stator rotations, (B, 3, 3).
        stator_axes: s_j, (m_s, 3).
        rotor_axes: x_k with polarity, rotor frame, (m_r, 3).
        curve: pole-pair torque curve.

    Returns:
        K, (B, 3, m_s) [N m/A].

    Examples:
        >>> import numpy as np
        >>> from swm_gym.physics.params import default
        >>> p = default()
        >>> g = p.geometry
        >>> K = torque_matrix(np.eye(3)[None], g.stator_axes, g.rotor_axes, p.curve)
        >>> K.shape
        (1, 3, 10)
    """
    r = np.einsum("bij,kj->bki", R, rotor_axes)  # (B, m_r, 3)
    c = np.einsum("js,bks->bjk", stator_axes, r)  # (B, m_s, m_r)
    v = np.einsum("bjk,bki->bji", curve.g(c), r)  # (B, m_s, 3)
    K = -np.cross(stator_axes[None], v)  # (B, m_s, 3)
    return np.swapaxes(K, 1, 2)


def forward_torque(K: np.ndarray, u: np.ndarray) -> np.ndarray:
    """T = K u: (B, 3, m_s), (B, m_s) -> (B, 3) [N m]."""
    return np.einsum("bij,bj->bi", K, u)


@dataclass(frozen=True)
class InverseResult:
    """Result of :func:`inverse_torque` (batch-first).

    Attributes:
        u: currents (B, m_s) [A], within the bounds.
        torque: torque actually produced K u, (B, 3) [N m].
        residual: |K u - T_d|, (B,) [N m].
        reachable: residual <= tol, (B,) bool: False means T_d cannot be produced within
            the current bounds (or K is singular in its direction); ``u`` is then the
            best the method can do (closest torque under the bounds for "bounded", the
            clipped minimum-norm solution for "clip").
        saturated: at least one current at a bound, (B,) bool.
    """

    u: np.ndarray
    torque: np.ndarray
    residual: np.ndarray
    reachable: np.ndarray
    saturated: np.ndarray


# damped least squares of the inverse torque model: damping starts below SIGMA_MIN and reaches
# DAMPING at a singular K [N m/A]; the compiled allocation (envs.task_nb) is given these
SIGMA_MIN = 1e-3
DAMPING = 1e-3
# the exact allocator's constant Tikhonov damping lam [N m/A]: min |K du - T|^2 + lam^2 |du|^2
# in the bounds (physics.allocation); its torque bias is ~(lam/sigma)^2 ~ 1e-8 relative
ALLOC_DAMPING = 1e-4
# the allocators the env's torque mode offers (TaskConfig.allocator)
ALLOCATORS = ("exact", "redistribute")


def inverse_torque(
    K: np.ndarray,
    T_d: np.ndarray,
    lower: np.ndarray | float | None = None,
    upper: np.ndarray | float | None = None,
    *,
    method: str = "clip",
    sigma_min: float = SIGMA_MIN,
    damping: float = DAMPING,
    tol: float = 1e-9,
) -> InverseResult:
    """Inverse torque model (eq. 12b) with regularization and explicit saturation.

    Minimum-norm currents u = K^T (K K^T + lam^2 I)^-1 T_d, where lam = 0 while the smallest
    singular value of K is >= ``sigma_min`` and grows smoothly to ``damping`` as it falls
    to 0 (damped least squares, so a near-singular K gives bounded currents instead of a
    blow-up). Bounds [lower, upper] (e.g. [-u_sat - u_spin, u_sat - u_spin] for increments
    on top of spin currents) are then enforced by ``method``:

    - "clip": clip the minimum-norm solution (cheap, batched; under-delivers when clipped);
    - "redistribute": redistributed pseudo-inverse (control allocation): clip, fix the currents
      that hit a bound, solve again for the remaining torque with the free currents, repeat
      (at most m_s times); reaches the bounded optimum in the cases we checked, at a fixed
      small cost (the env's torque mode uses it, in swm_gym.envs.task_nb);
    - "bounded": bounded least squares min |K u - T_d| s.t. bounds (scipy ``lsq_linear``),
      then the minimum-norm correction within the bounds is not sought; it is per sample;
    - "exact": the exact bounded, damped allocation min |K u - T_d|^2 + lam^2 |u|^2 in the
      bounds, lam = ALLOC_DAMPING (compiled active set, physics.allocation; the env's torque
      mode by default): never worse than "clip" in that objective, unique, batched.
      ``sigma_min``/``damping`` do not apply.

    Args:
        K: (B, 3, m_s) torque matrices.
        T_d: (B, 3) demanded torques [N m].
        lower: lower current bounds, a scalar or (B, m_s); None means unbounded.
        upper: upper current bounds, likewise.
        method: saturation handling, see above.
        sigma_min: singular-value threshold below which damping starts [N m/A].
        damping: damping lam at a fully singular K [N m/A].
        tol: residual below which T_d counts as reached [N m].

    Returns:
        :class:`InverseResult`.
    """
    K = np.asarray(K, dtype=float)
    T_d = np.asarray(T_d, dtype=float)
    if K.ndim != 3 or K.shape[1] != 3:
        raise ValueError(f"K must have shape (B, 3, m_s), got {K.shape}")
    if T_d.shape != K.shape[:2]:
        raise ValueError(f"T_d must have shape {K.shape[:2]}, got {T_d.shape}")
    if not np.all(np.isfinite(T_d)):
        raise ValueError("T_d contains non-finite values")
    B, _, m = K.shape
    lo = np.broadcast_to(-np.inf if lower is None else lower, (B, m)).astype(float)
    hi = np.broadcast_to(np.inf if upper is None else upper, (B, m)).astype(float)
    if np.any(lo > hi):
        raise ValueError("current bounds: lower > upper")
    KKt = K @ np.swapaxes(K, 1, 2)  # (B, 3, 3)
    smin = np.sqrt(np.maximum(np.linalg.eigvalsh(KKt)[:, 0], 0.0))
    ratio = np.clip(smin / sigma_min, 0.0, 1.0)
    lam2 = damping**2 * (1.0 - ratio**2)
    A = KKt + lam2[:, None, None] * np.eye(3)
    u = np.einsum("bji,bj->bi", K, np.linalg.solve(A, T_d[..., None])[..., 0])
    if method == "clip":
        u = np.clip(u, lo, hi)
    elif method == "redistribute":
        u = np.stack(
            [_redistribute(K[b], T_d[b], lo[b], hi[b], sigma_min, damping) for b in range(B)]
        )
    elif method == "exact":
        u = bounded_allocation(K, T_d, lo, hi, ALLOC_DAMPING)
    elif method == "bounded":
        from scipy.optimize import lsq_linear

        inside = np.all((u >= lo) & (u <= hi), axis=1)
        for b in np.flatnonzero(~inside):
            res = lsq_linear(K[b], T_d[b], bounds=(lo[b], hi[b]), method="bvls", tol=1e-12)
            u[b] = res.x
    else:
        raise ValueError(
            f"method: unknown {method!r}; use 'clip', 'redistribute', 'bounded' or 'exact'"
        )
    T = forward_torque(K, u)
    residual = np.linalg.norm(T - T_d, axis=1)
    eps = 1e-12
    saturated = np.any((u <= lo + eps) | (u >= hi - eps), axis=1)
    return InverseResult(
        u=u, torque=T, residual=residual, reachable=residual <= tol, saturated=saturated
    )


def _damped_min_norm(K: np.ndarray, T: np.ndarray, sigma_min: float, damping: float):
    """K^T (K K^T + lam^2 I)^-1 T for one (3, m) K, with inverse_torque's damping rule."""
    KKt = K @ K.T
    smin = np.sqrt(max(np.linalg.eigvalsh(KKt)[0], 0.0))
    ratio = min(max(smin / sigma_min, 0.0), 1.0)
    return K.T @ np.linalg.solve(KKt + damping**2 * (1 - ratio**2) * np.eye(3), T)


def _redistribute(K, T_d, lo, hi, sigma_min, damping):
    m = K.shape[1]
    u = np.zeros(m)
    free = np.ones(m, dtype=bool)
    for _ in range(m):
        du = np.zeros(m)
        du[free] = _damped_min_norm(K[:, free], T_d - K @ u, sigma_min, damping)
        un = u + du
        hit = free & ((un < lo) | (un > hi))
        u = np.clip(un, lo, hi)
        free &= ~hit
        if not hit.any() or not free.any():
            break
    return u


def _small_rotations(h: float) -> np.ndarray:
    """+-h rotations about X, Y, Z (stator frame): (6, 3, 3), order +x, -x, +y, -y, +z, -z."""

    out = []
    for rot in (rot_x, rot_y, rot_z):
        out.append(rot(np.array(h)))
        out.append(rot(np.array(-h)))
    return np.stack(out)


def magnetic_stiffness(
    R: np.ndarray,
    u: np.ndarray,
    stator_axes: np.ndarray,
    rotor_axes: np.ndarray,
    curve: TorqueCurve,
    h: float = 1e-6,
) -> np.ndarray:
    """Magnetic stiffness S = -dT/d(theta) at poses R under fixed currents u.

    theta is a small rotation of the rotor about the stator axes (R -> exp([theta]x) R), so
    S[:, i, j] = -dT_i/dtheta_j [N m/rad]. Because the torque is conservative, S is symmetric
    at an equilibrium; elsewhere S - S^T = [T]x, the cross-product matrix of the torque
    (rotations do not commute; tested). The pose is a stable equilibrium of the magnetic
    torque when it is torque-free and S is positive definite. Central differences, batched.

    Args:
        R: (B, 3, 3); u: (B, m_s). Returns (B, 3, 3).
    """
    P = _small_rotations(h)  # (6, 3, 3)
    B = R.shape[0]
    Rp = np.einsum("pij,bjk->bpik", P, R).reshape(B * 6, 3, 3)
    K = torque_matrix(Rp, stator_axes, rotor_axes, curve)
    T = forward_torque(K, np.repeat(u, 6, axis=0)).reshape(B, 6, 3)
    dT = (T[:, 0::2, :] - T[:, 1::2, :]) / (2 * h)  # (B, 3 axes j, 3 comps i)
    return -np.swapaxes(dT, 1, 2)


def find_equilibrium(
    R0: np.ndarray,
    u: np.ndarray,
    stator_axes: np.ndarray,
    rotor_axes: np.ndarray,
    curve: TorqueCurve,
    T_ext: np.ndarray | None = None,
    iters: int = 30,
    tol: float = 1e-13,
) -> tuple[np.ndarray, np.ndarray]:
    """Newton iteration for poses where K(R) u + T_ext = 0, starting at R0.

    Args:
        R0: (B, 3, 3); u: (B, m_s); T_ext: (B, 3) or None.

    Returns:
        (R, S): equilibrium rotations (B, 3, 3) and their stiffness (B, 3, 3).
    """

    R = np.array(R0, dtype=float)
    T_ext = np.zeros((R.shape[0], 3)) if T_ext is None else np.asarray(T_ext, dtype=float)
    for _ in range(iters):
        T = forward_torque(torque_matrix(R, stator_axes, rotor_axes, curve), u) + T_ext
        S = magnetic_stiffness(R, u, stator_axes, rotor_axes, curve)
        dth = np.linalg.solve(S, T[..., None])[..., 0]  # T - S dth = 0
        ang = np.linalg.norm(dth, axis=1, keepdims=True)
        axis = np.where(ang > 0, dth / np.maximum(ang, 1e-300), 0.0)
        half = 0.5 * ang
        dq = np.concatenate([np.cos(half), np.sin(half) * axis], axis=1)
        R = quat_to_matrix(quat_multiply(dq, matrix_to_quat(R)))
        if np.max(np.abs(T)) < tol:
            break
    return R, magnetic_stiffness(R, u, stator_axes, rotor_axes, curve)


def static_deflection_over_rows(geometry, curve: TorqueCurve, coils, T_ext: np.ndarray):
    """Small static rotation S^-1 T_ext [rad] (stator axes X, Y, Z) of the rotor at the
    zero-tilt detent of every Table 1 row under spin currents |u_m| = ``coils.u_spin``.

    Returns (rows, 3): the linear deflection of each row's detent under T_ext. Used for the
    calibration of the default torque curve (torque_curve.calibrated_curve).
    """

    rows = switching_rows(geometry)  # (n_rows, m_s)
    gam = row_detent_angles(geometry)  # (n_rows,)
    u = coils.u_spin * rows
    R = rot_z(gam)
    R, S = find_equilibrium(R, u, geometry.stator_axes, geometry.rotor_axes, curve)
    return np.linalg.solve(S, np.broadcast_to(T_ext, (len(gam), 3))[..., None])[..., 0]
