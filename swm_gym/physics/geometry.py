"""Rotations, batched: quaternion <-> rotation matrix <-> XYZ Euler <-> ZYZ Euler.

Conventions (docs/model.md, "Frames"):
- R maps rotor-frame vectors to the stator frame: r_k = R x_k.
- Quaternions are scalar-first unit quaternions q = [w, x, y, z] with the same meaning.
- XYZ Euler angles (alpha, beta, gamma): R = Rx(alpha) Ry(beta) Rz(gamma) (Fig. 2, eq. 8);
  singular (gimbal lock) at beta = +-pi/2, far outside the +-20 deg workspace.
- ZYZ Euler angles (alpha_bar, beta_bar, gamma_bar): R = Rz(alpha_bar) Ry(beta_bar) Rz(gamma_bar);
  beta_bar is the angle between the shaft and Z, alpha_bar the azimuth of the shaft (eq. 13);
  singular at beta_bar = 0 (upright shaft), where alpha_bar is set to 0.

All functions take arrays with any leading batch shape: (..., 4), (..., 3, 3), (..., 3).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "euler_xyz_to_matrix",
    "euler_zyz_to_matrix",
    "matrix_to_euler_xyz",
    "matrix_to_euler_zyz",
    "matrix_to_quat",
    "quat_from_euler_xyz",
    "quat_multiply",
    "quat_to_euler_xyz",
    "quat_to_matrix",
    "rot_x",
    "rot_y",
    "rot_z",
    "xyz_to_zyz",
    "zyz_to_xyz",
]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of unit quaternions q (..., 4) [w, x, y, z] -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = 1 - 2 * (yy + zz)
    out[..., 0, 1] = 2 * (xy - wz)
    out[..., 0, 2] = 2 * (xz + wy)
    out[..., 1, 0] = 2 * (xy + wz)
    out[..., 1, 1] = 1 - 2 * (xx + zz)
    out[..., 1, 2] = 2 * (yz - wx)
    out[..., 2, 0] = 2 * (xz - wy)
    out[..., 2, 1] = 2 * (yz + wx)
    out[..., 2, 2] = 1 - 2 * (xx + yy)
    return out


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (..., 4) with w >= 0 of rotation matrices (..., 3, 3) (Shepperd's method,
    branch on the largest of w, x, y, z so that no division by a small number occurs)."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    # each branch computes all four components from the largest one
    t0 = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2
    b0 = np.stack(
        [
            0.25 * t0,
            (R[..., 2, 1] - R[..., 1, 2]) / t0,
            (R[..., 0, 2] - R[..., 2, 0]) / t0,
            (R[..., 1, 0] - R[..., 0, 1]) / t0,
        ],
        axis=-1,
    )
    t1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2
    b1 = np.stack(
        [
            (R[..., 2, 1] - R[..., 1, 2]) / t1,
            0.25 * t1,
            (R[..., 0, 1] + R[..., 1, 0]) / t1,
            (R[..., 0, 2] + R[..., 2, 0]) / t1,
        ],
        axis=-1,
    )
    t2 = np.sqrt(np.maximum(1.0 - m00 + m11 - m22, 1e-300)) * 2
    b2 = np.stack(
        [
            (R[..., 0, 2] - R[..., 2, 0]) / t2,
            (R[..., 0, 1] + R[..., 1, 0]) / t2,
            0.25 * t2,
            (R[..., 1, 2] + R[..., 2, 1]) / t2,
        ],
        axis=-1,
    )
    t3 = np.sqrt(np.maximum(1.0 - m00 - m11 + m22, 1e-300)) * 2
    b3 = np.stack(
        [
            (R[..., 1, 0] - R[..., 0, 1]) / t3,
            (R[..., 0, 2] + R[..., 2, 0]) / t3,
            (R[..., 1, 2] + R[..., 2, 1]) / t3,
            0.25 * t3,
        ],
        axis=-1,
    )
    q = np.select([k[..., None] == i for i in range(4)], [b0, b1, b2, b3])
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of quaternions (..., 4)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _rot(angle: np.ndarray, axis: int) -> np.ndarray:
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros((*a.shape, 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def rot_x(a: np.ndarray) -> np.ndarray:
    """Rx(a), shape (..., 3, 3)."""
    return _rot(a, 0)


def rot_y(a: np.ndarray) -> np.ndarray:
    """Ry(a), shape (..., 3, 3)."""
    return _rot(a, 1)


def rot_z(a: np.ndarray) -> np.ndarray:
    """Rz(a), shape (..., 3, 3)."""
    return _rot(a, 2)


def euler_xyz_to_matrix(angles: np.ndarray) -> np.ndarray:
    """R = Rx(alpha) Ry(beta) Rz(gamma) for angles (..., 3) -> (..., 3, 3)."""
    a = np.asarray(angles, dtype=float)
    return rot_x(a[..., 0]) @ rot_y(a[..., 1]) @ rot_z(a[..., 2])


def matrix_to_euler_xyz(R: np.ndarray) -> np.ndarray:
    """XYZ Euler angles (alpha, beta, gamma) (..., 3) of R (..., 3, 3).

    R = [[cb cg, -cb sg, sb], [., ., -sa cb], [., ., ca cb]], so beta = asin(R02),
    alpha = atan2(-R12, R22), gamma = atan2(-R01, R00); beta in [-pi/2, pi/2].
    At gimbal lock (|cos beta| < 1e-12) gamma is set to 0 and alpha = atan2(R21, R11).
    """
    R = np.asarray(R, dtype=float)
    sb = np.clip(R[..., 0, 2], -1.0, 1.0)
    beta = np.arcsin(sb)
    lock = np.hypot(R[..., 0, 0], R[..., 0, 1]) < 1e-12
    alpha = np.where(
        lock, np.arctan2(R[..., 2, 1], R[..., 1, 1]), np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    )
    gamma = np.where(lock, 0.0, np.arctan2(-R[..., 0, 1], R[..., 0, 0]))
    return np.stack([alpha, beta, gamma], axis=-1)


def euler_zyz_to_matrix(angles: np.ndarray) -> np.ndarray:
    """R = Rz(alpha_bar) Ry(beta_bar) Rz(gamma_bar) for angles (..., 3) -> (..., 3, 3)."""
    a = np.asarray(angles, dtype=float)
    return rot_z(a[..., 0]) @ rot_y(a[..., 1]) @ rot_z(a[..., 2])


def matrix_to_euler_zyz(R: np.ndarray) -> np.ndarray:
    """ZYZ Euler angles (alpha_bar, beta_bar, gamma_bar) (..., 3) of R (..., 3, 3).

    The shaft R e_z = [ca sb, sa sb, cb], so beta_bar = acos(R22) in [0, pi],
    alpha_bar = atan2(R12, R02), gamma_bar = atan2(R21, -R20). At the singularity
    (sin beta_bar < 1e-12) alpha_bar = 0 and gamma_bar carries the whole rotation about Z.
    """
    R = np.asarray(R, dtype=float)
    sbb = np.hypot(R[..., 0, 2], R[..., 1, 2])
    beta_bar = np.arctan2(sbb, R[..., 2, 2])
    sing = sbb < 1e-12
    alpha_bar = np.where(sing, 0.0, np.arctan2(R[..., 1, 2], R[..., 0, 2]))
    # at beta_bar = 0: R = Rz(ab + gb); at beta_bar = pi: R = Rz(ab) Ry(pi) Rz(gb)
    gamma_sing = np.where(
        R[..., 2, 2] > 0,
        np.arctan2(R[..., 1, 0], R[..., 0, 0]),
        np.arctan2(R[..., 1, 0], -R[..., 0, 0]),
    )
    gamma_bar = np.where(sing, gamma_sing, np.arctan2(R[..., 2, 1], -R[..., 2, 0]))
    return np.stack([alpha_bar, beta_bar, gamma_bar], axis=-1)


def quat_from_euler_xyz(angles: np.ndarray) -> np.ndarray:
    """Quaternion (..., 4) of XYZ Euler angles (..., 3): q = qx(alpha) qy(beta) qz(gamma).

    Examples:
        >>> import numpy as np
        >>> q = quat_from_euler_xyz(np.array([[0.1, -0.2, 1.0]]))
        >>> np.allclose(quat_to_euler_xyz(q), [[0.1, -0.2, 1.0]])
        True
    """
    a = np.asarray(angles, dtype=float) / 2
    z = np.zeros(a.shape[:-1])
    qx = np.stack([np.cos(a[..., 0]), np.sin(a[..., 0]), z, z], axis=-1)
    qy = np.stack([np.cos(a[..., 1]), z, np.sin(a[..., 1]), z], axis=-1)
    qz = np.stack([np.cos(a[..., 2]), z, z, np.sin(a[..., 2])], axis=-1)
    return quat_multiply(quat_multiply(qx, qy), qz)


def quat_to_euler_xyz(q: np.ndarray) -> np.ndarray:
    """XYZ Euler angles (..., 3) of quaternions (..., 4)."""
    return matrix_to_euler_xyz(quat_to_matrix(q))


def xyz_to_zyz(angles: np.ndarray) -> np.ndarray:
    """XYZ (alpha, beta, gamma) -> ZYZ (alpha_bar, beta_bar, gamma_bar), (..., 3)."""
    return matrix_to_euler_zyz(euler_xyz_to_matrix(angles))


def zyz_to_xyz(angles: np.ndarray) -> np.ndarray:
    """ZYZ (alpha_bar, beta_bar, gamma_bar) -> XYZ (alpha, beta, gamma), (..., 3)."""
    return matrix_to_euler_xyz(euler_zyz_to_matrix(angles))
