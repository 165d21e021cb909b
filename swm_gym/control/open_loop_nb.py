"""Compiled twin of :mod:`swm_gym.control.open_loop`: the feed-forward (``ol``) and the
paper's Fourier law (``ol-fourier``, eq. 14) for B envs in one call; :class:`OpenLoopKernel` and
:class:`FourierKernel` are their bindings. tests/test_controllers_compiled.py checks them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from swm_gym.control.context import obs_batch
from swm_gym.control.context_nb import (
    COL_AT,
    COL_BT,
    COL_CF,
    COL_CG,
    COL_SF,
    COL_SG,
    CUR_USPIN,
    V_T,
    Model,
    clip1,
    col,
    controller_scratch,
    feedforward_torque,
    model_consts,
    row_currents,
)
from swm_gym.envs.layout import layout
from swm_gym.physics.binding import FASTMATH, RangeKernel

_c = np.ascontiguousarray


@njit(cache=True, fastmath=FASTMATH)
def _ol_one(b, obs, m, actions, sc):
    """OpenLoop.act for env b: the feed-forward torque of the current row."""
    o = obs[b]
    c = m.cols
    gamma = math.atan2(col(o, c[COL_SG]), col(o, c[COL_CG]))
    theta = math.atan2(col(o, c[COL_SF]), col(o, c[COL_CF]))
    u_spin = sc.cur[CUR_USPIN]
    row_currents(m, theta, u_spin)
    T = sc.v[V_T]
    feedforward_torque(m, col(o, c[COL_AT]), col(o, c[COL_BT]), gamma, u_spin, T, sc)
    actions[b, 0] = clip1(T[0] / m.torque_scale)
    actions[b, 1] = clip1(T[1] / m.torque_scale)


@njit(cache=True)
def _ol_chunk(lo, hi, obs, m, actions):
    sc = controller_scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
    for b in range(lo, hi):
        _ol_one(b, obs, m, actions, sc)


_OL1 = 3 + len(Model._fields)  # args: lo, hi, obs, Model, actions


@njit(cache=True, nogil=True)
def _ol_range(*args):
    _ol_chunk(args[0], args[1], args[2], Model(*args[3:_OL1]), args[_OL1])


@njit(cache=True)
def _fourier_one(b, obs, at, bt, A, Bc, C0, D, E, actions):
    """OpenLoopFourier.act for env b: eq. 14 at the target's ZYZ angles (geometry.xyz_to_zyz
    of (alpha_d, beta_d, 0)), u_ab / 2 clipped (the env's current mode: u_ab,j = 2 a_j).
    Without contraction (FMA): the fitted coefficients reach 1e7 and cancel to O(1), so a
    fused multiply-add would move the result by ~1e-9."""
    a, bb = float(obs[b, at]), float(obs[b, bt])
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(bb), math.sin(bb)
    # R = Rx(a) Ry(b): R02 = sb, R12 = -sa cb, R22 = ca cb (geometry.matrix_to_euler_zyz)
    r02, r12, r22 = sb, -sa * cb, ca * cb
    sbb = math.hypot(r02, r12)
    beta_bar = math.atan2(sbb, r22)
    alpha_bar = 0.0 if sbb < 1e-12 else math.atan2(r12, r02)
    for j in range(actions.shape[1]):
        f1 = 0.0
        for i in range(2):
            f1 += A[j, i] * math.cos((i + 1) * alpha_bar) + Bc[j, i] * math.sin((i + 1) * alpha_bar)
        s2 = 0.0
        for i in range(3):
            s2 += D[j, i] * math.cos((i + 1) * beta_bar) + E[j, i] * math.sin((i + 1) * beta_bar)
        actions[b, j] = clip1(f1 * (C0[j] + s2) / 2.0)


@njit(cache=True, nogil=True)
def _fourier_range(lo, hi, obs, at, bt, A, Bc, C0, D, E, actions):
    for b in range(lo, hi):
        _fourier_one(b, obs, at, bt, A, Bc, C0, D, E, actions)


class OpenLoopKernel:
    """The compiled act of a :class:`swm_gym.control.open_loop.OpenLoop`."""

    def __init__(self, ctx: Any, num_threads: int | str | None = None):
        self.model = model_consts(ctx)
        self.mode = ctx.observation_mode
        self.dim = layout(self.mode).dim
        self._fn = RangeKernel(_ol_range, num_threads)

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = obs_batch(obs, self.mode, self.dim)
        actions = np.empty((o.shape[0], 2))
        self._fn.get(o.shape[0])(o, *self.model, actions)
        return actions


class FourierKernel:
    """The compiled act of a :class:`swm_gym.control.open_loop.OpenLoopFourier`."""

    def __init__(self, ctx: Any, law: Any, num_threads: int | str | None = None):
        lay = layout(ctx.observation_mode)
        self.mode = ctx.observation_mode
        self.dim = lay.dim
        self.cols = (lay.index("alpha_target"), lay.index("beta_target"))
        self.coef = tuple(_c(np.asarray(x, dtype=np.float64)) for x in (law.a, law.b, law.c0))
        self.coef += tuple(_c(np.asarray(x, dtype=np.float64)) for x in (law.d, law.e))
        self._fn = RangeKernel(_fourier_range, num_threads)

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = obs_batch(obs, self.mode, self.dim)
        actions = np.empty((o.shape[0], self.coef[0].shape[0]))
        self._fn.get(o.shape[0])(o, *self.cols, *self.coef, actions)
        return actions
