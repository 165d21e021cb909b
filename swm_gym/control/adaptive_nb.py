"""Compiled twin of the adaptive estimator's model step (control.adaptive.GainEstimator.predict):
the nominal Lagrangian model over one period (RK4, the predictive observers' substeps) with the
currents' torque scaled by the gain g and the friction by the damping factor h, for several
(g, h) per env in one call (the estimate and its two forward differences). The Kalman
correction and covariance stay numpy (11 x 11 per env: a few einsums). tests/test_adaptive.py
checks it against the numpy reference."""

from __future__ import annotations

import numpy as np
from numba import njit

from swm_gym.control.context_nb import controller_scratch, model_consts
from swm_gym.control.observer_nb import observer_predict_with

__all__ = ["ScaledPredictor"]


@njit(cache=True)
def _predictions(m, n_sub, x1, x2, u, d, gs, hs, p1, p2, sc, ug, fr):
    # p1[k, b], p2[k, b] (3,): env b's period from (x1[b], x2[b]) under the currents
    # gs[k, b] u[b] with the friction hs[k, b] x the model's, plus the held acceleration d[b]
    n_var, n_env = gs.shape
    for b in range(n_env):
        for k in range(n_var):
            for j in range(u.shape[1]):
                ug[j] = gs[k, b] * u[b, j]
            for i in range(3):
                fr[i] = hs[k, b] * m.friction[i]
            observer_predict_with(m, n_sub, x1[b], x2[b], ug, d[b], p1[k, b], p2[k, b], sc, fr)


class ScaledPredictor:
    """The model step of :meth:`GainEstimator.predict` for the context ``ctx`` (its curve as
    the kernels tabulate it) and ``n_sub`` RK4 substeps per period."""

    def __init__(self, ctx, n_sub: int):
        self.model = model_consts(ctx)
        self.n_sub = int(n_sub)
        m = self.model
        self.scratch = controller_scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
        self.ug = np.empty(m.stator_cols.shape[1])
        self.fr = np.empty(3)

    def __call__(self, x1, x2, u, d, gs, hs):
        """(p1, p2), each (K, B, 3): the period from (x1, x2) (B, 3) under the currents u
        (B, m_s) for the K gain and damping rows gs, hs (K, B), plus d (B, 3)."""
        n_var, n_env = gs.shape
        p1 = np.empty((n_var, n_env, 3))
        p2 = np.empty((n_var, n_env, 3))
        f = np.ascontiguousarray
        _predictions(
            self.model, self.n_sub, f(x1, dtype=float), f(x2, dtype=float), f(u, dtype=float),
            f(d, dtype=float), f(gs, dtype=float), f(hs, dtype=float), p1, p2, self.scratch,
            self.ug, self.fr,
        )  # fmt: skip
        return p1, p2
