"""Compiled twin of :mod:`swm_gym.physics.geometry`: rotation matrices and XYZ Euler angles of
one rotor, as ``inline="always"`` building blocks of the compiled kernels, and
:func:`euler_state` for a batch.

- :func:`quat_matrix` transcribes ``geometry.quat_to_matrix``;
- :func:`euler_xyz_matrix` transcribes ``geometry.euler_xyz_to_matrix`` (R = Rx(a) Ry(b) Rz(g));
- :func:`euler6` transcribes ``geometry.matrix_to_euler_xyz`` with the inverse of
  ``lagrangian.body_rate_jacobian`` (the angles and their rates).

tests/test_kernel.py checks them against the numpy reference.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["euler6", "euler_state", "euler_xyz_matrix", "quat_matrix"]


@njit(cache=True, inline="always")
def quat_matrix(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    R[0, 0] = 1 - 2 * (yy + zz)
    R[0, 1] = 2 * (xy - wz)
    R[0, 2] = 2 * (xz + wy)
    R[1, 0] = 2 * (xy + wz)
    R[1, 1] = 1 - 2 * (xx + zz)
    R[1, 2] = 2 * (yz - wx)
    R[2, 0] = 2 * (xz - wy)
    R[2, 1] = 2 * (yz + wx)
    R[2, 2] = 1 - 2 * (xx + yy)


@njit(cache=True, inline="always")
def euler6(q, om, R, out):
    # geometry.matrix_to_euler_xyz and the inverse of lagrangian.body_rate_jacobian
    quat_matrix(q, R)
    sb = min(max(R[0, 2], -1.0), 1.0)
    beta = math.asin(sb)
    alpha = math.atan2(-R[1, 2], R[2, 2])
    gamma = math.atan2(-R[0, 1], R[0, 0])
    cb, cg, sg = math.cos(beta), math.cos(gamma), math.sin(gamma)
    a_dot = (cg * om[0] - sg * om[1]) / cb
    out[0] = alpha
    out[1] = beta
    out[2] = gamma
    out[3] = a_dot
    out[4] = sg * om[0] + cg * om[1]
    out[5] = om[2] - sb * a_dot


@njit(cache=True)
def _euler_state(quat, omega, out):
    R = np.empty((3, 3))
    for b in range(quat.shape[0]):
        euler6(quat[b], omega[b], R, out[b])


def euler_state(quat: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(alpha, beta, gamma, alpha_dot, beta_dot, gamma_dot) (B, 6) of quat (B, 4) and body
    rates omega (B, 3): geometry.quat_to_euler_xyz and dynamics.euler_rates, fused."""
    out = np.empty((quat.shape[0], 6))
    _euler_state(quat, omega, out)
    return out


@njit(cache=True, inline="always")
def euler_xyz_matrix(a, b, g, R):
    # R = Rx(a) Ry(b) Rz(g) (geometry.euler_xyz_to_matrix)
    ca, sa, cb, sb, cg, sg = (
        math.cos(a),
        math.sin(a),
        math.cos(b),
        math.sin(b),
        math.cos(g),
        math.sin(g),
    )
    R[0, 0] = cb * cg
    R[0, 1] = -cb * sg
    R[0, 2] = sb
    R[1, 0] = sa * sb * cg + ca * sg
    R[1, 1] = -sa * sb * sg + ca * cg
    R[1, 2] = -sa * cb
    R[2, 0] = -ca * sb * cg + sa * sg
    R[2, 1] = ca * sb * sg + sa * cg
    R[2, 2] = ca * cb
