"""Compiled model periods for the controllers whose estimators are numpy (control.adaptive's
GainEstimator, control.predictor's Predicted): the currents the env's driver applies for a
command (:meth:`ModelStep.currents`: context.allocate_currents) and the nominal Lagrangian model
over one period under them (:meth:`ModelStep.periods`: the RK4 of observer.HighGainObserver.predict,
optionally with the currents' torque scaled by a gain g and the friction by a damping factor h,
several (g, h) per env in one call: the adaptive estimate and its two forward differences). The
Kalman corrections stay numpy. tests/test_adaptive.py and tests/test_predictor.py check both
against the numpy reference."""

from __future__ import annotations

import numpy as np
from numba import njit

from swm_gym.control.context_nb import (
    CUR_DU,
    CUR_U,
    CUR_USPIN,
    allocate_m,
    clip1,
    controller_scratch,
    model_consts,
    row_currents,
    torque_matrix_at,
)
from swm_gym.control.observer_nb import observer_predict_with

__all__ = ["ModelStep"]


@njit(cache=True)
def _currents(m, a, theta, pose, out, sc, T):
    # out[b] (m_s,): the spin row of theta[b] plus the allocation at pose[b] (XYZ angles) of
    # the torque request of the action a[b] (2,), clipped to the coils' limit
    u_spin, du = sc.cur[CUR_USPIN], sc.cur[CUR_DU]
    for b in range(a.shape[0]):
        row_currents(m, theta[b], u_spin)
        torque_matrix_at(m, pose[b, 0], pose[b, 1], pose[b, 2], sc.R, sc.r, sc.K0)
        T[0] = m.torque_scale * clip1(a[b, 0])
        T[1] = m.torque_scale * clip1(a[b, 1])
        T[2] = 0.0
        allocate_m(m, sc.K0, T, u_spin, du, sc, False)
        for j in range(u_spin.shape[0]):
            out[b, j] = min(max(u_spin[j] + du[j], -m.u_sat), m.u_sat)


@njit(cache=True)
def _periods(m, n_sub, x1, x2, u, d, gs, hs, p1, p2, sc, fr):
    # p1[k, b], p2[k, b] (3,): env b's period from (x1[b], x2[b]) under the currents
    # gs[k, b] u[b] with the friction hs[k, b] x the model's, plus the held acceleration d[b]
    ug = sc.cur[CUR_U]
    n_var, n_env = gs.shape
    for b in range(n_env):
        for k in range(n_var):
            for j in range(u.shape[1]):
                ug[j] = gs[k, b] * u[b, j]
            for i in range(3):
                fr[i] = hs[k, b] * m.friction[i]
            observer_predict_with(m, n_sub, x1[b], x2[b], ug, d[b], p1[k, b], p2[k, b], sc, fr)


def _f(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


class ModelStep:
    """The compiled model pieces for the context ``ctx`` (its curve as the kernels tabulate it,
    its allocator and torque scale) with ``n_sub`` RK4 substeps per period."""

    def __init__(self, ctx, n_sub: int):
        self.model = m = model_consts(ctx)
        self.n_sub = int(n_sub)
        self.scratch = controller_scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
        self._T = np.empty(3)
        self._fr = np.empty(3)

    def currents(self, a, theta, pose) -> np.ndarray:
        """(B, m_s): what context.allocate_currents(ctx, pose, spin_row_currents(ctx, theta),
        torque_from_action(a, ctx.torque_scale)) gives, for actions a (B, 2), electrical
        angles theta (B,) and XYZ poses (B, 3)."""
        out = np.empty((len(a), self.model.stator_cols.shape[1]))
        _currents(self.model, _f(a), _f(theta), _f(pose), out, self.scratch, self._T)
        return out

    def periods(self, x1, x2, u, d, gs=None, hs=None):
        """(p1, p2), each (K, B, 3): the period from (x1, x2) (B, 3) under the currents u
        (B, m_s) plus the held accelerations d (B, 3), for the K gain and damping rows gs, hs
        (K, B) (None: one row of 1, the nominal model)."""
        ones = np.ones((1, len(x1)))
        gs = ones if gs is None else _f(gs)
        hs = ones if hs is None else _f(hs)
        p1 = np.empty((*gs.shape, 3))
        p2 = np.empty((*gs.shape, 3))
        _periods(self.model, self.n_sub, _f(x1), _f(x2), _f(u), _f(d), gs, hs, p1, p2,
                 self.scratch, self._fr)  # fmt: skip
        return p1, p2
