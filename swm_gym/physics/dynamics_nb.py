"""Compiled twin of :mod:`swm_gym.physics.dynamics`: the rigid-body rates and the RK4 step.

:func:`rk4_period` advances B rotors over one control period (RK4 substeps, zero-order-hold
currents), the same integrator as ``dynamics.rk4_step``; :func:`rk4_one` is one rotor's, the
building block of the env's step (envs.task_nb). Per-rotor parameters (inertia, friction,
curve scale) are arrays, so a vector env with domain randomization runs in one call. The
arithmetic is strict IEEE (physics.binding.FASTMATH is empty), so the results do not depend
on how or when the code was compiled (tests/test_compile_cache.py) nor on the serial or
threaded build. tests/test_kernel.py checks these against the numpy reference.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from swm_gym.physics.binding import FASTMATH
from swm_gym.physics.geometry_nb import quat_matrix
from swm_gym.physics.torque_nb import KernelParams, torque_matrix_one

__all__ = ["rigid_body_rates", "rk4_one", "rk4_period"]


@njit(cache=True, inline="always")
def _deriv(q, om, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, dq, dw):
    quat_matrix(q, R)
    torque_matrix_one(R, St, X, table, scale, r, K)
    _deriv_k(q, om, u, T_ext, inertia, friction, R, K, dq, dw)


@njit(cache=True, inline="always")
def _deriv_k(q, om, u, T_ext, inertia, friction, R, K, dq, dw):
    # the derivatives with the torque matrix K at q given (R = R(q))
    T0 = T_ext[0]
    T1 = T_ext[1]
    T2 = T_ext[2]
    for j in range(u.shape[0]):
        T0 += K[0, j] * u[j]
        T1 += K[1, j] * u[j]
        T2 += K[2, j] * u[j]
    rigid_body_rates(q, om, R, T0, T1, T2, inertia, friction, dq, dw)


@njit(cache=True, inline="always")
def rigid_body_rates(q, om, R, T0, T1, T2, inertia, friction, dq, dw):
    # dynamics.derivatives' rigid body: Euler's equations under the stator-frame torque T and
    # the body-axis viscous friction, and q_dot = 1/2 q * [0, w]
    t0 = R[0, 0] * T0 + R[1, 0] * T1 + R[2, 0] * T2  # tau = R^T T
    t1 = R[0, 1] * T0 + R[1, 1] * T1 + R[2, 1] * T2
    t2 = R[0, 2] * T0 + R[1, 2] * T1 + R[2, 2] * T2
    I0, I1, I2 = inertia[0], inertia[1], inertia[2]
    w0, w1, w2 = om[0], om[1], om[2]
    L0, L1, L2 = I0 * w0, I1 * w1, I2 * w2
    dw[0] = (t0 - (w1 * L2 - w2 * L1) - friction[0] * w0) / I0
    dw[1] = (t1 - (w2 * L0 - w0 * L2) - friction[1] * w1) / I1
    dw[2] = (t2 - (w0 * L1 - w1 * L0) - friction[2] * w2) / I2
    a, b, c, d = q[0], q[1], q[2], q[3]
    dq[0] = 0.5 * (-b * w0 - c * w1 - d * w2)
    dq[1] = 0.5 * (a * w0 + c * w2 - d * w1)
    dq[2] = 0.5 * (a * w1 - b * w2 + d * w0)
    dq[3] = 0.5 * (a * w2 + b * w1 - c * w0)


@njit(cache=True, fastmath=FASTMATH)
def rk4_one(
    q, om, u, T_ext, inertia, friction, St, X, table, scale, n_sub, h, R, r, K, buf, K0, use_k0
):
    # use_k0: K0 is the torque matrix at the starting q already (the task's allocation
    # evaluated it): the first stage uses it instead of evaluating it again
    k1q, k2q, k3q, k4q = buf[0, :4], buf[1, :4], buf[2, :4], buf[3, :4]
    k1w, k2w, k3w, k4w = buf[0, 4:7], buf[1, 4:7], buf[2, 4:7], buf[3, 4:7]
    qt, wt = buf[4, :4], buf[4, 4:7]
    for sub in range(n_sub):
        if sub == 0 and use_k0:
            quat_matrix(q, R)
            _deriv_k(q, om, u, T_ext, inertia, friction, R, K0, k1q, k1w)
        else:
            _deriv(q, om, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, k1q, k1w)
        for i in range(4):
            qt[i] = q[i] + 0.5 * h * k1q[i]
        for i in range(3):
            wt[i] = om[i] + 0.5 * h * k1w[i]
        _deriv(qt, wt, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, k2q, k2w)
        for i in range(4):
            qt[i] = q[i] + 0.5 * h * k2q[i]
        for i in range(3):
            wt[i] = om[i] + 0.5 * h * k2w[i]
        _deriv(qt, wt, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, k3q, k3w)
        for i in range(4):
            qt[i] = q[i] + h * k3q[i]
        for i in range(3):
            wt[i] = om[i] + h * k3w[i]
        _deriv(qt, wt, u, T_ext, inertia, friction, St, X, table, scale, R, r, K, k4q, k4w)
        n = 0.0
        for i in range(4):
            q[i] = q[i] + (h / 6) * (k1q[i] + 2 * k2q[i] + 2 * k3q[i] + k4q[i])
            n += q[i] * q[i]
        n = math.sqrt(n)
        for i in range(4):
            q[i] = q[i] / n
        for i in range(3):
            om[i] = om[i] + (h / 6) * (k1w[i] + 2 * k2w[i] + 2 * k3w[i] + k4w[i])


@njit(cache=True)
def _rk4_chunk(lo, hi, quat, omega, u, T_ext, inertia, friction, scale, St, X, table, n_sub, dt):
    h = dt / n_sub
    R = np.empty((3, 3))
    r = np.empty((X.shape[0], 3 + St.shape[1]))
    K = np.empty((3, St.shape[1]))
    buf = np.empty((5, 7))
    # False, but typed bool: a literal False would compile rk4_one (and rk4_one_el above) a
    # second time for the Literal[bool] type, besides the task kernel's bool (~10 s cold)
    no_k0 = n_sub < 0
    for b in range(lo, hi):
        rk4_one(
            quat[b],
            omega[b],
            u[b],
            T_ext[b],
            inertia[b],
            friction[b],
            St,
            X,
            table,
            scale[b],
            n_sub,
            h,
            R,
            r,
            K,
            buf,
            K,
            no_k0,
        )


# Two entry points (numba's cache keys on the function, not on ``parallel``).
@njit(cache=True)
def _rk4_serial(quat, omega, u, T_ext, inertia, friction, scale, St, X, table, n_sub, dt):
    _rk4_chunk(
        0, quat.shape[0], quat, omega, u, T_ext, inertia, friction, scale, St, X, table, n_sub, dt
    )


@njit(cache=True, parallel=True)
def _rk4_parallel(quat, omega, u, T_ext, inertia, friction, scale, St, X, table, n_sub, dt):
    B = quat.shape[0]
    n = min(B, 64)
    for c in prange(n):
        _rk4_chunk(
            c * B // n,
            (c + 1) * B // n,
            quat,
            omega,
            u,
            T_ext,
            inertia,
            friction,
            scale,
            St,
            X,
            table,
            n_sub,
            dt,
        )


def rk4_period(
    quat: np.ndarray,
    omega: np.ndarray,
    u: np.ndarray,
    T_ext: np.ndarray,
    inertia: np.ndarray,
    friction: np.ndarray,
    curve_scale: np.ndarray,
    kp: KernelParams,
    n_sub: int,
    dt: float,
    parallel: bool | None = None,
) -> None:
    """In place: advance quat (B, 4) and omega (B, 3) by one control period ``dt``.

    Same integrator as dynamics.rk4_step. inertia (B, 3) = (I_t, I_t, I_a) per rotor,
    friction (B, 3) the body-axis coefficients (c_tilt, c_tilt, c_spin), curve_scale (B,)
    multiplies the curve. ``parallel`` (default: B >= 64) spreads rotors over threads.
    """
    if parallel is None:
        parallel = quat.shape[0] >= 64
    fn = _rk4_parallel if parallel else _rk4_serial
    fn(
        quat,
        omega,
        u,
        T_ext,
        inertia,
        friction,
        curve_scale,
        kp.stator_cols,
        kp.rotor_axes,
        kp.table,
        int(n_sub),
        float(dt),
    )
