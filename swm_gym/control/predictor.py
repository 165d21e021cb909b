"""Latency handling in front of any full-state controller: a state predictor over the declared
delay (``pid-predicted``; docs/controllers.md, "The delay predictor").

With an actuation delay of D periods and a sensing delay of s, the observation at tick k is the
sensor's of tick k - s and the command sent now acts from tick k + D. :class:`Predicted` runs a
Kalman extended-state observer (control.observer, ``kalman=True``) on the measured angles, whose
prediction integrates the nominal model under the currents that really act in each period (the
commands sent D periods before, from its own buffer), and then predicts the state at tick
k + D through the nominal model under the commands already sent (the last s + D), with the
estimated disturbance held. The inner controller, built for the same task without latency,
acts on the full-state observation of that predicted state: its command is the one the
predicted state needs when it arrives. The switching rows of the predicted periods come from
the rows the observations carried: the row advances by the step of its last change every
``sps`` periods, both measured from the observed changes (until two changes were seen, the row
is held). A fractional actuation delay is rounded to whole periods in the prediction.

The inner controller may be any full-state controller of the registry (its observation is
synthesized: the predicted angles, rates, spin angle and rate, the target and the predicted
row); the observer reads only the measured angles, so the predictor serves orientation-only
observations too. ``backend`` is the inner controller's; the predictor is numpy (with
"compiled", its model periods compiled on the kernels' tabulated curve, as the compiled
controllers' model is). In front of a compiled ``pid-scheduled`` without an observer of its own
(``pid-predicted``, ``pid-predicted-observer``) the whole act is one kernel
(control.predictor_nb), bit for bit the composition (tests/test_predictor.py).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    allocate_currents,
    model_context,
    require_modes,
    spin_row_currents,
    to_action,
    torque_for_moments,
    unpack_obs,
)
from swm_gym.control.feedback import PDState
from swm_gym.control.observer import HighGainObserver, ObserverState
from swm_gym.control.observer_nb import ModelStep
from swm_gym.control.predictor_nb import PredictedKernel
from swm_gym.control.scheduled import ROBUST_W_DT, ROBUST_ZETA, ScheduledPID, ShapedState
from swm_gym.envs.actuation import torque_from_action
from swm_gym.envs.layout import observe
from swm_gym.physics.lagrangian import mass_matrix

__all__ = ["Predicted", "PredictedState", "RowTracker", "horizon"]

_TWO_PI = 2.0 * math.pi


def horizon(ctx: ControllerContext) -> tuple[int, int]:
    """(D, s): the actuation delay in whole periods (rounded) and the sensing delay."""
    return round(ctx.actuation_delay), int(ctx.sensing_delay)


def _wrap(x: np.ndarray) -> np.ndarray:
    return (x + math.pi) % _TWO_PI - math.pi


class RowTracker(NamedTuple):
    """The switching rows seen so far, per env: the last row's electrical angle, the periods
    since it changed, the period of the changes (0: not measured yet) and their step [rad]."""

    theta: np.ndarray  # (B,)
    age: np.ndarray  # (B,) int
    sps: np.ndarray  # (B,) int
    step: np.ndarray  # (B,)
    changed: np.ndarray  # (B,) bool: a change was seen


def _track(tr: RowTracker, theta: np.ndarray, fresh: np.ndarray) -> RowTracker:
    d = _wrap(theta - tr.theta)
    change = (np.abs(d) > 1e-6) & ~fresh
    sps = np.where(change & tr.changed, tr.age + 1, tr.sps)
    step = np.where(change, d, tr.step)
    age = np.where(change | fresh, 0, tr.age + 1)
    changed = (tr.changed | change) & ~fresh
    sps = np.where(fresh, 0, sps)
    step = np.where(fresh, 0.0, step)
    return RowTracker(theta.copy(), age, sps, step, changed)


def _theta_ahead(tr: RowTracker, j: int) -> np.ndarray:
    """The row's electrical angle j periods after the last observation (held while the period
    of the changes is unknown)."""
    safe = np.maximum(tr.sps, 1)
    n = np.where(tr.sps > 0, (tr.age + j) // safe - tr.age // safe, 0)
    return tr.theta + n * tr.step


class PredictedState(NamedTuple):
    observer: ObserverState
    actions: np.ndarray  # (B, s + D, 2) the commands sent, oldest first
    rows: RowTracker
    inner: Any


class Predicted:
    """The delay predictor in front of ``inner`` (a registry name of a full-state controller,
    built by ``make_inner``; module doc). It reads the measured angles of the context's
    observation mode, full or orientation; ``inner_options`` go to the inner controller,
    ``observer_params`` to the Kalman observer (control.observer.HighGainObserver)."""

    def __init__(
        self,
        ctx: ControllerContext,
        make_inner: Callable[..., Any],
        name: str = "pid-predicted",
        inner: str = "pid-scheduled",
        inner_options: dict | None = None,
        observer_params: dict | None = None,
        cancel_disturbance: bool = True,
        backend: str = "compiled",
        num_threads: int | str | None = None,
    ):
        require_modes(ctx, "torque", None)
        self.ctx = ctx
        self.name = name
        self.D, self.s = horizon(ctx)
        # the inner controller: the same task without latency, on full observations
        # (``make_inner(name, ctx, backend=, num_threads=, **options)``: the registry's)
        self.inner_ctx = dataclasses.replace(
            ctx, observation_mode="full", actuation_delay=0.0, sensing_delay=0
        )
        # pid-scheduled with the period-matched torque and the robust design unless told
        # otherwise
        if inner_options is None:
            robust = {"ripple": True, "w_dt": ROBUST_W_DT, "zeta": ROBUST_ZETA}
            inner_options = robust if inner == "pid-scheduled" else {}
        self.inner = make_inner(
            inner, self.inner_ctx, backend=backend, num_threads=num_threads, **inner_options
        )
        self.backend = self.inner.backend
        self._options: dict[str, Any] = {
            "make_inner": make_inner,
            "name": name,
            "inner": inner,
            "inner_options": inner_options,
            "observer_params": observer_params,
            "cancel_disturbance": cancel_disturbance,
            "backend": backend,
            "num_threads": num_threads,
        }
        op = {"kalman": True, "substep_scale": 2.0, **(observer_params or {})}
        # the compiled build's model reads the curve from the kernels' table (control.context_nb):
        # so does its predictor, so that both backends predict with the same curve
        self.model_ctx = model_ctx = model_context(ctx, self.backend)
        self.observer = HighGainObserver(model_ctx, disturbance=True, **op)
        # its model periods compiled (control.observer_nb) with the compiled inner controller
        self.step = ModelStep(ctx, self.observer.n_sub) if self.backend == "compiled" else None
        self.env_overrides = {"action_mode": "torque", "observation_mode": ctx.observation_mode}
        self.cancel_disturbance = bool(cancel_disturbance)
        # in front of a compiled pid-scheduled (no observer of its own) the whole act is one
        # kernel (control.predictor_nb), the same arithmetic as the composition below
        fused = (
            self.step is not None
            and isinstance(self.inner, ScheduledPID)
            and self.inner._kernel is not None
            and not self.inner._observer
        )
        self._kernel = PredictedKernel(self, num_threads) if fused else None

    def with_context(self, ctx: ControllerContext) -> Predicted:
        """The same predictor (and inner controller) for another context."""
        return Predicted(ctx, **self._options)

    def init_state(self, num_envs: int) -> PredictedState:
        z = np.zeros(num_envs)
        rows = RowTracker(z, np.zeros(num_envs, int), np.zeros(num_envs, int), z.copy(),
                          np.zeros(num_envs, bool))  # fmt: skip
        return PredictedState(
            self.observer.init_state(num_envs),
            np.zeros((num_envs, self.s + self.D, 2)),
            rows,
            self.inner.init_state(num_envs),
        )

    def restart(self, state: PredictedState, idx: np.ndarray) -> PredictedState:
        acts = state.actions.copy()
        acts[idx] = 0.0
        return PredictedState(
            self.observer.restart(state.observer, idx),
            acts,
            state.rows,  # a fresh observer restarts the tracker (act)
            self.inner.restart(state.inner, idx),
        )

    def _step(self, x1, x2, x3, a, theta):
        """The nominal model over one period under the command a (B, 2) on the row theta."""
        if self.step is not None:
            p1, p2 = self.step.periods(x1, x2, self.step.currents(a, theta, x1), x3)
            return p1[0], p2[0]
        ctx = self.model_ctx
        u_spin = spin_row_currents(ctx, theta)
        u = allocate_currents(ctx, x1, u_spin, torque_from_action(a, ctx.torque_scale))
        return self.observer.predict(x1, x2, u, np.zeros((x1.shape[0], 3)), x3)

    def predict(self, obs: np.ndarray, state: PredictedState):
        """(x1 (B, 3), x2 (B, 3), theta (B,), the observer's state updated, the row tracker,
        the observation by name): the state predicted for the tick when a command sent now
        acts, its row, and the estimator's parts for :meth:`act`."""
        ctx = self.ctx
        o = unpack_obs(obs, ctx.observation_mode)
        ob = state.observer
        fresh = ob.fresh.copy()
        y = self.observer.measurement(ob, o.angles, o.gamma)
        ob = self.observer.update(ob, y)
        rows = _track(state.rows, o.theta, fresh)
        acts = state.actions
        n = self.s + self.D
        if n == 0:
            return ob.x1, ob.x2, o.theta, ob, rows, o
        # the observer's prediction for its next measurement: the command acting in the
        # measured period (sent D periods before it), on its row; then the rest of the sent
        # commands, to the tick when the command sent now arrives
        p1, p2 = self._step(ob.x1, ob.x2, ob.x3, acts[:, 0], o.theta)
        ob = ob._replace(pred_x1=p1, pred_x2=p2, pred_x3=ob.x3)
        x1, x2 = p1, p2
        for j in range(1, n):
            x1, x2 = self._step(x1, x2, ob.x3, acts[:, j], _theta_ahead(rows, j))
        return x1, x2, _theta_ahead(rows, n), ob, rows, o

    def act(self, obs: np.ndarray, state: PredictedState):
        if self._kernel is not None:
            return self._fused_act(obs, state)
        ctx = self.ctx
        x1, x2, theta, ob, rows, o = self.predict(obs, state)
        # the full observation of the predicted state, as the env's exact sensor would give it
        euler = np.concatenate([x1, x2], axis=1)
        full = observe("full", euler, o.target, np.zeros_like(x1), theta)
        a, inner = self.inner.act(full, state.inner)
        if self.cancel_disturbance:  # the estimated disturbance acceleration, cancelled
            r = self.model_ctx.params.rotor
            M = mass_matrix(x1, r.I_a, r.I_t)[:, :2, :2]
            Q = np.einsum("bij,bj->bi", M, ob.x3[:, :2])
            a = np.clip(a - to_action(ctx, torque_for_moments(Q, x1[:, 0])), -1.0, 1.0)
        acts = state.actions
        if self.s + self.D == 0:  # no latency: the command sent now acts in this period
            p1, p2 = self._step(ob.x1, ob.x2, ob.x3, a, o.theta)
            ob = ob._replace(pred_x1=p1, pred_x2=p2, pred_x3=ob.x3)
        else:
            acts = np.concatenate([acts[:, 1:], a[:, None]], axis=1)
        return a, PredictedState(ob, acts, rows, inner)

    def _fused_act(self, obs: np.ndarray, state: PredictedState):
        assert self._kernel is not None
        a, ob, acts, rows, inner = self._kernel.act(obs, state)
        shaped = ShapedState(inner[0], inner[1], inner[2], PDState(inner[3], None))
        return a, PredictedState(ObserverState(*ob), acts, RowTracker(*rows), shaped)
