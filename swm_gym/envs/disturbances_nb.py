"""Compiled twin of :mod:`swm_gym.envs.disturbances`: the Ornstein-Uhlenbeck knots of a draw
(:func:`ou_knots`) and the block evaluation of every kind (:func:`prepare_rows`,
:func:`evaluate_rows`), in the reference's order of operations, so that a batch and single
envs see bit-identical torques. tests/test_env.py checks them against the numpy reference."""

from __future__ import annotations

import math

from numba import njit

__all__ = ["evaluate_rows", "ou_knots", "prepare_rows"]


@njit(cache=True)
def ou_knots(x0, z, a, b, planar, out):
    # out[k] = x_k, x_{k+1} = a x_k + b z_k (z component 0 if planar)
    x0_, x1_, x2_ = x0[0], x0[1], x0[2]
    for k in range(out.shape[0]):
        out[k, 0] = x0_
        out[k, 1] = x1_
        out[k, 2] = x2_
        x0_ = a * x0_ + b * z[k, 0]
        x1_ = a * x1_ + b * z[k, 1]
        x2_ = 0.0 if planar else a * x2_ + b * z[k, 2]


_TWO_PI = 2 * math.pi


@njit(cache=True)
def prepare_rows(freq, phase, amp, idx, t, period, tm, arg):
    # tm = np.mod(t, period) (numba's float % is Python's, as numpy's: fmod, the sign fixed,
    # +0.0 for an exact multiple) or t if period is 0; arg = 2 pi f t + phase, grouped as
    # numpy groups it. Returns whether any env of idx has a sinusoid.
    any_sin = False
    for r in range(idx.shape[0]):
        i = idx[r]
        w = _TWO_PI * freq[i]
        ph = phase[i]
        if amp[i, 0] != 0.0 or amp[i, 1] != 0.0 or amp[i, 2] != 0.0:
            any_sin = True
        for q in range(t.shape[1]):
            x = t[r, q]
            tm[r, q] = x % period if period != 0.0 else x
            arg[r, q] = w * x + ph
    return any_sin


@njit(cache=True)
def evaluate_rows(
    onsets, jumps, sin_amp, sin, pulse_t, pulse_v, ou, bound, idx, tm, ou_dt, pulse_width, out
):
    # evaluate_disturbance's operations per sample, in its order: each einsum sums over the
    # events in order from 0.0 (x + 0.0 * v included, as numpy does), the sinusoid adds
    # amp * sin (skipped when sin is empty: no env of idx has one, the term is +-0.0), the
    # norm is sqrt((x^2 + y^2) + z^2) (numpy's reduction over the 3 components)
    n_seg = onsets.shape[1]
    last = ou.shape[1] - 2
    has_sin = sin.shape[0] > 0
    for r in range(idx.shape[0]):
        i = idx[r]
        b = bound[i]
        for q in range(tm.shape[1]):
            t = tm[r, q]
            T0 = T1 = T2 = 0.0
            for s in range(n_seg):
                on = 1.0 if t >= onsets[i, s] else 0.0
                T0 += on * jumps[i, s, 0]
                T1 += on * jumps[i, s, 1]
                T2 += on * jumps[i, s, 2]
            if has_sin:
                v = sin[r, q]
                T0 = T0 + sin_amp[i, 0] * v
                T1 = T1 + sin_amp[i, 1] * v
                T2 = T2 + sin_amp[i, 2] * v
            P0 = P1 = P2 = 0.0
            for s in range(n_seg):
                pt = pulse_t[i, s]
                on = 1.0 if (t >= pt and t < pt + pulse_width) else 0.0
                P0 += on * pulse_v[i, s, 0]
                P1 += on * pulse_v[i, s, 1]
                P2 += on * pulse_v[i, s, 2]
            T0 = T0 + P0
            T1 = T1 + P1
            T2 = T2 + P2
            x = t / ou_dt
            j = min(max(math.floor(x), 0), last)  # (numba's floor of a float is an int)
            f = x - j
            g = 1 - f
            T0 = T0 + (g * ou[i, j, 0] + f * ou[i, j + 1, 0])
            T1 = T1 + (g * ou[i, j, 1] + f * ou[i, j + 1, 1])
            T2 = T2 + (g * ou[i, j, 2] + f * ou[i, j + 1, 2])
            n = math.sqrt((T0 * T0 + T1 * T1) + T2 * T2)
            if n > b:
                h = b / max(n, 1e-300)
                T0, T1, T2 = T0 * h, T1 * h, T2 * h
            out[i, q, 0] = T0
            out[i, q, 1] = T1
            out[i, q, 2] = T2
