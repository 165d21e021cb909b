"""LQR from the linearized model (``lqr``; python-control, the ``control`` extra).

The predictive torque (control.feedback.predictive_torque) cancels the magnetic torque of the
spin currents at mid-period, so what the feedback sees is the rotor's tilt under commanded
generalized accelerations v (Q = M(q) v), linearized at the operating point with the spin's
gyroscopic coupling, plus the drive's actuation lag:

    e'' = -h J e' + a,   a' = (v - a) / tau,   h = I_a gamma_dot / I_t,  J = [[0, 1], [-1, 0]]

per tilt axis pair (alpha, beta), e the tilt error, with the integral of e appended (LQI), tau
as in control.scheduled (the coil's L/R with the coil model, plus the latency; no lag state
when tau = 0). Discretized with the zero-order hold at the control period (``control.c2d``) and
solved by ``control.dlqr`` with Bryson's weights from the same physical limits as
``pid-scheduled``: an error of e_lin = 0.5 deg, a rate of w_ref e_lin, an integral of e_lin / w_ref
and an acceleration of half the torque range (torque_scale / (2 I_t)), w_ref =
control.scheduled.schedule(ctx).w (so the weights, not hand-tuned gains, carry the limits). The
lag state is not measured: the controller integrates it from its own commands. Reference
shaping and anti-windup as in ``pid-scheduled``. ``backend="compiled"`` (default) runs the act
in one compiled call (control.lqr_nb.LQRKernel); ``backend="numpy"`` is the reference.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    check_backend,
    require_modes,
    spin_row_currents,
    to_action,
    unpack_obs,
)
from swm_gym.control.feedback import predictive_torque
from swm_gym.control.lqr_nb import LQRKernel
from swm_gym.control.scheduled import E_LIN, Shaper, schedule
from swm_gym.physics.lagrangian import mass_matrix

__all__ = ["INTEGRAL_LIMIT", "LQR", "LQRState", "lqr_design"]

INTEGRAL_LIMIT = 0.05  # |int e dt| bound [rad s] (as PD's integral_limit)


def lqr_design(ctx: ControllerContext) -> dict:
    """(K (2, n), A_d, B_d, tau, weights): the discrete LQI design for the context."""
    try:
        import control as ct
    except ImportError as e:  # pragma: no cover - the extra is in dev
        raise ImportError(
            "the lqr controller needs python-control: pip install 'swm-gym[control]'"
        ) from e
    p = ctx.params
    g = schedule(ctx)
    h = p.rotor.I_a * ctx.spin_rate / p.rotor.I_t
    tau = (ctx.actuation_delay + ctx.sensing_delay) * ctx.dt
    if ctx.coil_dynamics:
        tau += p.electrical.inductance / p.electrical.resistance
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    I2 = np.eye(2)
    lag = tau > 0
    # states: e (2), e' (2), int e (2) [, a (2)]
    n = 8 if lag else 6
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    A[0:2, 2:4] = I2
    A[2:4, 2:4] = -h * J
    A[4:6, 0:2] = I2
    if lag:
        A[2:4, 6:8] = I2
        A[6:8, 6:8] = -I2 / tau
        B[6:8, :] = I2 / tau
    else:
        B[2:4, :] = I2
    u_max = ctx.torque_scale / (2.0 * p.rotor.I_t)
    w = g.w
    qd = [1 / E_LIN**2] * 2 + [1 / (w * E_LIN) ** 2] * 2 + [(w / E_LIN) ** 2 / 100] * 2
    if lag:
        qd += [1 / u_max**2] * 2
    Q = np.diag(qd)
    R = np.eye(2) / u_max**2
    sys_d = ct.c2d(ct.ss(A, B, np.eye(n), np.zeros((n, 2))), ctx.dt, method="zoh")
    K, _, _ = ct.dlqr(sys_d.A, sys_d.B, Q, R)
    return {"K": np.asarray(K), "A_d": sys_d.A, "B_d": sys_d.B, "tau": tau, "Q": Q, "R": R}


class LQRState(NamedTuple):
    ref: np.ndarray  # (B, 2) shaped reference [rad]
    ref_rate: np.ndarray  # (B, 2)
    started: np.ndarray  # (B,) bool
    integral: np.ndarray  # (B, 2) int e dt [rad s]
    accel: np.ndarray  # (B, 2) the lag state a (integrated from the commands) [rad/s^2]


class LQR:
    """``lqr``: v = -K [e, e', int e (, a)] on the predictive-torque structure (module doc)."""

    def __init__(
        self,
        ctx: ControllerContext,
        name: str = "lqr",
        backend: str = "compiled",
        num_threads: int | str | None = None,
    ):
        require_modes(ctx, "torque", "full")
        self.ctx = ctx
        self.name = name
        self.design = lqr_design(ctx)
        g = schedule(ctx)
        self.shaper = Shaper(v_max=g.w * E_LIN, a_max=g.w * g.w * E_LIN)
        self.integral_limit = INTEGRAL_LIMIT
        self.env_overrides = {"action_mode": "torque", "observation_mode": "full"}
        self.backend = check_backend(backend)
        self.num_threads = num_threads
        self._kernel = LQRKernel(self, num_threads) if self.backend == "compiled" else None

    def with_context(self, ctx: ControllerContext) -> LQR:
        new = LQR.__new__(LQR)
        new.__dict__.update(self.__dict__)
        new.ctx = ctx
        if self.backend == "compiled":
            new._kernel = LQRKernel(new, self.num_threads)
        return new

    def init_state(self, num_envs: int) -> LQRState:
        z = np.zeros((num_envs, 2))
        return LQRState(z, z.copy(), np.zeros(num_envs, bool), z.copy(), z.copy())

    def restart(self, state: LQRState, idx: np.ndarray) -> LQRState:
        started, integral, accel = state.started.copy(), state.integral.copy(), state.accel.copy()
        started[idx] = False
        integral[idx] = 0.0
        accel[idx] = 0.0
        return state._replace(started=started, integral=integral, accel=accel)

    def act(self, obs: np.ndarray, state: LQRState):
        if self._kernel is not None:
            a, fields = self._kernel.act(obs, state)
            return a, LQRState(*fields)
        ctx = self.ctx
        o = unpack_obs(obs, ctx.observation_mode)
        assert o.rates is not None and o.spin_rate is not None
        q = o.angles
        B = q.shape[0]
        ref = np.where(state.started[:, None], state.ref, q)
        rd = np.where(state.started[:, None], state.ref_rate, 0.0)
        ref, rd = self.shaper.step(ref, rd, o.target, ctx.dt)
        e = q - ref
        integral = np.clip(state.integral + e * ctx.dt, -self.integral_limit, self.integral_limit)
        d = self.design
        K = d["K"]
        x = [e, o.rates - rd, integral]
        if d["tau"] > 0:
            x.append(state.accel)
        v = -np.concatenate(x, axis=1) @ K.T
        y = np.concatenate([q, o.gamma[:, None]], axis=1)
        rates3 = np.concatenate([o.rates, o.spin_rate[:, None]], axis=1)
        r = ctx.params.rotor
        v3 = np.concatenate([v, np.zeros((B, 1))], axis=1)
        Q_fb = np.einsum("bij,bj->bi", mass_matrix(y, r.I_a, r.I_t), v3)[:, :2]
        T = predictive_torque(ctx, y, rates3, spin_row_currents(ctx, o.theta), Q_fb)
        sat = np.any(np.abs(T[:, :2]) >= ctx.torque_scale, axis=1)
        integral = np.where(sat[:, None], state.integral, integral)  # anti-windup
        accel = state.accel
        if d["tau"] > 0:  # the lag state, integrated from the command (exact for a held v)
            f = math.exp(-ctx.dt / d["tau"])
            accel = f * accel + (1 - f) * v
        return to_action(ctx, T), LQRState(ref, rd, np.ones(B, bool), integral, accel)
