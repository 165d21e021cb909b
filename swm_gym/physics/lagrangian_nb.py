"""Compiled twin of :mod:`swm_gym.physics.lagrangian`, for one rotor: the generalized
force Q = J_s^T T (eq. 8c corrected), the mass matrix times a vector (eq. 8a corrected) and the
generalized accelerations q2_dot = M^-1 (Q - C - C_f) (eq. 8), with the body-axis viscous
friction C_f = J^T diag(c) J q2.

The numpy functions stay the reference (tests/test_controllers_compiled.py checks these
against them to rounding). One difference in form, none in value: M^-1 uses the block
structure of M instead of an LU factorization. With m00 = I_t cb^2 + I_a sb^2, m02 = I_a sb,
the Schur complement of I_a is m00 - m02^2 / I_a = I_t cb^2 exactly, so

    x0 = (r0 - sb r2) / (I_t cb^2),   x1 = r1 / I_t,   x2 = r2 / I_a - sb x0

(no cancellation; singular at gimbal lock, cb = 0, as M is).

All functions take the angles as scalars (so that, inlined next to the rotation matrix of the
same pose, their sines and cosines are computed once) and small float64 arrays of one rotor
(q2, T, v, out: (3,)); they are ``inline="always"`` building blocks for the batched kernels
(the control package's compiled twins, control.*_nb).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["generalized_force_one", "lagrangian_accel_one", "mass_times_one"]


@njit(cache=True, inline="always")
def generalized_force_one(alpha, beta, T, Q):
    """Q (3,) = J_s^T T of the stator-frame torque T (3,) at the angles alpha, beta (eq. 8c,
    lagrangian.generalized_force)."""
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    TX, TY, TZ = T[0], T[1], T[2]
    Q[0] = TX
    Q[1] = ca * TY + sa * TZ
    Q[2] = sb * TX - sa * cb * TY + ca * cb * TZ


@njit(cache=True, inline="always")
def mass_times_one(beta, v, I_a, I_t, out):
    """out (3,) = M(q1) v (eq. 8a corrected, M13 = M31 = +I_a sin beta; lagrangian.mass_matrix)."""
    cb, sb = math.cos(beta), math.sin(beta)
    m00 = I_t * cb**2 + I_a * sb**2
    m02 = I_a * sb
    out[0] = m00 * v[0] + m02 * v[2]
    out[1] = I_t * v[1]
    out[2] = m02 * v[0] + I_a * v[2]


@njit(cache=True, inline="always")
def lagrangian_accel_one(a, b, g, q2, T, I_a, I_t, friction, out):
    """out (3,) = q2_dot = M^-1 (Q - C - C_f) (eq. 8; lagrangian.lagrangian_accel) at the
    angles q1 = (a, b, g), rates q2 (3,), stator-frame torque T (3,) and the body-axis
    friction coefficients friction (3,)."""
    cb, sb, cg, sg = math.cos(b), math.sin(b), math.cos(g), math.sin(g)
    a_, b_, g_ = q2[0], q2[1], q2[2]
    # body rates w = J q2 (lagrangian.body_rate_jacobian), then C_f = J^T diag(c) w
    w0 = friction[0] * (cb * cg * a_ + sg * b_)
    w1 = friction[1] * (-cb * sg * a_ + cg * b_)
    w2 = friction[2] * (sb * a_ + g_)
    cf0 = cb * cg * w0 - cb * sg * w1 + sb * w2
    cf1 = sg * w0 + cg * w1
    cf2 = w2
    # C(q1, q2), eq. 8b corrected (lagrangian.coriolis)
    d = I_a - I_t
    c0 = 2 * d * sb * cb * a_ * b_ + I_a * cb * b_ * g_
    c1 = -d * sb * cb * a_**2 - I_a * cb * a_ * g_
    c2 = I_a * cb * a_ * b_
    # Q = J_s^T T (eq. 8c)
    ca, sa = math.cos(a), math.sin(a)
    r0 = T[0] - c0 - cf0
    r1 = ca * T[1] + sa * T[2] - c1 - cf1
    r2 = sb * T[0] - sa * cb * T[1] + ca * cb * T[2] - c2 - cf2
    # M^-1 by the Schur complement I_t cb^2 of I_a (module doc)
    x0 = (r0 - sb * r2) / (I_t * cb * cb)
    out[0] = x0
    out[1] = r1 / I_t
    out[2] = r2 / I_a - sb * x0
