"""The jump-aware estimate in front of the MPC's Kalman ESO (``mpc-jump``; docs/controllers.md,
"The jump-aware estimator").

The ESO of the MPC (control.observer, ``kalman=True``) has one bandwidth: a slow design passes
little sensor noise but follows a jump of the torque late, a fast one the reverse. SWM-v1's
torques are mostly piecewise constant (steps, multisteps, pulses) and sometimes smooth (a
sinusoid, band-limited noise). :class:`JumpBank` runs in numpy before the (compiled or numpy)
kernel and changes nothing but the observer's prediction for the period, per env and tilt axis
(alpha, beta; the spin angle is the drive's):

- **A bank of designs.** K steady-state Kalman ESO gains L_k, for design times ``times`` from
  slow to fast (for the transition with the model's friction, ``friction_design``). The kernel
  runs the observer's own gains L_0 of the slowest time. The designs are carried as offsets from the
  running estimate, linear in the error (the model's prediction is the same for all, so the
  difference of two estimates evolves by the period's transition Phi, with the model's
  friction): delta_k^- = Phi delta_k, nu_k = nu - C delta_k^-, delta_k = delta_k^- + L_k nu_k -
  L_s nu. Each design's normalized innovation nu_k^2 / S_k (clipped at ``clip``) is averaged
  with the forgetting factor ``forget``; the slowest design whose average is below ``kappa``
  runs (else the one with the smallest average). A switch moves the estimate to that design's.
- **Any gain through the prior.** The kernel corrects with L_0: x = p + L_0 (y - C p). Setting
  the prior p' = p + (I - L_0 C)^-1 (L_s - L_0) nu makes its result p + L_s nu, the running
  design's correction.
- **Jumps** (the generalized likelihood ratio of Willsky and Jones): a jump of the disturbance
  acceleration by D at the start of the period m innovations ago leaves the innovations
  D rho_1 .. D rho_m, with rho_j = C e_j^-, e_1^- = Phi e_3, e_{j+1}^- = Phi (I - L C) e_j^-
  (the running design's error dynamics). Over the last ``window`` innovations, the most likely
  m gives l_m = (sum rho nu)^2 / (S sum rho^2); above ``threshold`` (a chi-square(1) level),
  D = sum rho nu / sum rho^2, the prior gets ``share`` D e_m^- and the stored innovations lose
  as much. The test pauses while its firing rate (averaged with ``forget``) is above
  ``max_rate``: that is a plant unlike the model, whose corrections would feed back through the
  commands (docs/controllers.md).

Where one period of the design torque (KALMAN_DISTURBANCE_NM) moves the angle by less than
MIN_SNR times the sensor's noise, a jump cannot be told from noise within a few periods and the
bank is not used (:func:`jump_snr`).
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np

from swm_gym.control.context import ControllerContext
from swm_gym.control.observer import (
    KALMAN_DISTURBANCE_NM,
    ObserverState,
    kalman_eso_gains,
    measurement_noise,
)
from swm_gym.physics.lagrangian import lagrangian_accel

__all__ = ["JUMP_QZ", "JUMP_RHO", "JUMP_TIMES", "JumpBank", "JumpState", "jump_snr"]

# the bank's design times [s], slow to fast (KALMAN_DISTURBANCE_NM drifting over each), and its
# rules: chosen on the tuning episodes (seeds 10,000,000..; docs/controllers.md)
JUMP_TIMES = (1000.0, 100.0, 30.0, 10.0, 3.0, 1.0)
JUMP_WINDOW = 10  # innovations the jump test looks back
JUMP_THRESHOLD = 36.0  # on l_m, chi-square(1): 6 sigma
JUMP_FORGET = 0.99  # the innovation averages' forgetting factor (100 periods)
JUMP_KAPPA = 1.5  # the largest average normalized innovation of a design that may run
JUMP_CLIP = 4.0  # each normalized innovation's share of the average is clipped here
JUMP_SHARE = 0.7  # the share of an estimated jump that the correction applies
JUMP_MAX_RATE = 0.2  # the test pauses while its firing rate is above this [per period]
MIN_SNR = 5.0
# the MPC's integral weight and input weight with the bank (mpc's: 0.3 and 1e-2): its estimate
# leaves less to the integral and passes less noise
JUMP_QZ = 0.03
JUMP_RHO = 3e-3
# a tilt rate [rad/s] above which an estimate is not physical (the friction's terminal rate
# under the actuator's full 5 N m is 250 rad/s): a correction that leads there, or to anything
# non-finite, is dropped and the env's bank restarts (a diverging loop, not a torque jump)
MAX_RATE = 1e3


def jump_snr(ctx: ControllerContext) -> float:
    """How many of the sensor's noise SDs one period of the design torque moves the tilt (from
    rest, no friction): (KALMAN_DISTURBANCE_NM / I_t) dt^2 / 2 / sigma."""
    a = KALMAN_DISTURBANCE_NM / ctx.params.rotor.I_t
    return a * ctx.dt**2 / 2.0 / measurement_noise(ctx)


class JumpState(NamedTuple):
    """Per env (B) and tilt axis (2): the running design, the other designs' offsets (B, 2, K,
    3), their innovation averages (B, 2, K), the running design's last innovations (B, 2, W,
    newest first) and how many are valid (B, 2), and the periods since the env's start (B,)."""

    sel: np.ndarray
    off: np.ndarray
    avg: np.ndarray
    hist: np.ndarray
    filled: np.ndarray
    age: np.ndarray
    rate: np.ndarray  # (B, 2): the jump test's recent firing rate (averaged with ``forget``)


def _transition(ctx: ControllerContext) -> np.ndarray:
    """(2, 3, 3): the period's transition of (angle, rate, disturbance acceleration) per tilt
    axis at rest and zero tilt, with the model's friction (exact for the linear part)."""
    from scipy.linalg import expm

    r = ctx.params.rotor
    z = np.zeros((2, 3))
    rates = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    f = -np.diagonal(lagrangian_accel(z, rates, np.zeros((2, 3)), r.I_a, r.I_t, r.friction_axes))
    out = np.empty((2, 3, 3))
    for a in range(2):
        A = np.array([[0.0, 1.0, 0.0], [0.0, -f[a], 1.0], [0.0, 0.0, 0.0]])
        out[a] = expm(A * ctx.dt)
    return out


def _kalman(Phi: np.ndarray, sigma: float, accel_rate: float, dt: float) -> np.ndarray:
    """Steady-state Kalman gains (3,) of observer.kalman_eso_gains's model with the transition
    ``Phi`` (the friction's)."""
    from scipy.linalg import solve_discrete_are

    C = np.array([[1.0, 0.0, 0.0]])
    W = np.zeros((3, 3))
    W[2, 2] = accel_rate**2 * dt
    P = solve_discrete_are(Phi.T, C.T, W, np.array([[sigma**2]]))
    return (P @ C.T / (C @ P @ C.T + sigma**2)).ravel()


def _stationary(F: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """P = sum_k F^k Q F^k' (the stationary covariance of x+ = F x + w, cov w = Q, F stable) by
    doubling: 2^60 terms, exact to rounding for any spectral radius below 1 - 1e-15."""
    P, A = Q.copy(), F.copy()
    for _ in range(60):
        P = P + A @ P @ A.T
        A = A @ A
    return P


class JumpBank:
    """The bank and the jump test (module doc) for the context ``ctx``; ``times`` etc.: the
    rules (JUMP_*). The kernel's observer must run the gains of ``times[0]``
    (:attr:`base_time`)."""

    times: tuple[float, ...]
    window: int
    threshold: float
    forget: float
    kappa: float
    clip: float
    share: float
    max_rate: float
    friction_design: bool
    Phi: np.ndarray
    L: np.ndarray
    L_kernel: np.ndarray
    S: np.ndarray
    T: np.ndarray
    prior: np.ndarray
    den: np.ndarray
    emulate: np.ndarray

    def __init__(
        self,
        ctx: ControllerContext,
        times: tuple = JUMP_TIMES,
        window: int = JUMP_WINDOW,
        threshold: float = JUMP_THRESHOLD,
        forget: float = JUMP_FORGET,
        kappa: float = JUMP_KAPPA,
        clip: float = JUMP_CLIP,
        friction_design: bool = True,
        share: float = JUMP_SHARE,
        max_rate: float = JUMP_MAX_RATE,
    ):
        ok = isinstance(times, tuple | list) and len(times) >= 1
        ok = ok and all(isinstance(t, numbers.Real) and not isinstance(t, bool) for t in times)
        t = np.asarray(times, dtype=float) if ok else np.array([math.nan])
        if not (np.all(np.isfinite(t)) and np.all(t > 0) and np.all(np.diff(t) < 0)):
            raise ValueError(f"times: design times [s], > 0 and decreasing, got {times!r}")
        if isinstance(window, bool) or not isinstance(window, numbers.Integral) or window < 1:
            raise ValueError(f"window: an integer >= 1, got {window!r}")
        for key, v, lo, hi in (("threshold", threshold, 0.0, math.inf),
                               ("forget", forget, 0.0, 1.0), ("kappa", kappa, 0.0, math.inf),
                               ("clip", clip, 0.0, math.inf)):  # fmt: skip
            x = float(v) if isinstance(v, numbers.Real) and not isinstance(v, bool) else math.nan
            if not (lo < x < hi):
                raise ValueError(f"{key}: must be a number in ({lo:g}, {hi:g}), got {v!r}")
        self.ctx = ctx
        self.times = tuple(float(v) for v in t)
        self.window = W = int(window)
        self.threshold, self.forget = float(threshold), float(forget)
        self.kappa, self.clip = float(kappa), float(clip)
        x = float(share) if isinstance(share, numbers.Real) and not isinstance(share, bool) else 0.0
        if not 0.0 < x <= 1.0:
            raise ValueError(f"share: must be a number in (0, 1], got {share!r}")
        self.share = x
        x = (
            float(max_rate)
            if isinstance(max_rate, numbers.Real) and not isinstance(max_rate, bool)
            else 0.0
        )
        if not x > 0.0:
            raise ValueError(f"max_rate: must be a number > 0, got {max_rate!r}")
        self.max_rate = x
        if not isinstance(friction_design, bool):
            raise ValueError(f"friction_design: True or False, got {friction_design!r}")
        self.friction_design = friction_design
        sigma = measurement_noise(ctx)
        I_t = ctx.params.rotor.I_t
        rates = KALMAN_DISTURBANCE_NM / I_t / np.sqrt(t)
        self.Phi = Phi = _transition(ctx)
        K = len(t)
        C = np.array([1.0, 0.0, 0.0])
        # the kernel's own gains (the slowest design, frictionless, as HighGainObserver's) and
        # the bank's (2, K, 3): the same designs for the transition with the model's friction
        self.L_kernel = kalman_eso_gains(sigma, rates[0], ctx.dt)[0]
        if friction_design:
            self.L = np.array([[_kalman(Phi[a], sigma, q, ctx.dt) for q in rates]
                               for a in range(2)])  # fmt: skip
        else:
            self.L = np.broadcast_to(
                np.array([kalman_eso_gains(sigma, q, ctx.dt)[0] for q in rates]), (2, K, 3)
            ).copy()
        self.S = np.empty((2, K))  # the innovations' variance of each design (no disturbance)
        self.T = np.zeros((2, K, W, W))  # T[a, k, i, m] = rho_{m - i + 1} (i <= m)
        self.prior = np.empty((2, K, W, 3))  # e_m^-
        for a in range(2):
            for k in range(K):
                L = self.L[a, k]
                F = Phi[a] @ (np.eye(3) - np.outer(L, C))
                Q = Phi[a] @ np.outer(L, L) @ Phi[a].T * sigma**2
                self.S[a, k] = _stationary(F, Q)[0, 0] + sigma**2
                e = Phi[a] @ np.array([0.0, 0.0, 1.0])
                rho = np.empty(W)
                for j in range(W):
                    self.prior[a, k, j] = e
                    rho[j] = e[0]
                    e = F @ e
                for m in range(W):
                    self.T[a, k, : m + 1, m] = rho[m::-1]
        self.den = np.einsum("akim->akm", self.T**2)  # sum_{j <= m} rho_j^2, (2, K, W)
        # (I - L_0 C)^-1: the prior's shift that makes the kernel's L_0 correct with L_s
        self.emulate = np.linalg.inv(np.eye(3) - np.outer(self.L_kernel, C))

    @property
    def base_time(self) -> float:
        """The design time [s] of the kernel's own gains (the slowest)."""
        return self.times[0]

    def init_state(self, num_envs: int) -> JumpState:
        B, K, W = num_envs, len(self.times), self.window
        return JumpState(
            np.zeros((B, 2), dtype=np.int64),
            np.zeros((B, 2, K, 3)),
            np.ones((B, 2, K)),
            np.zeros((B, 2, W)),
            np.zeros((B, 2), dtype=np.int64),
            np.zeros(B, dtype=np.int64),
            np.zeros((B, 2)),
        )

    def restart(self, state: JumpState, idx: np.ndarray) -> JumpState:
        """Start the envs ``idx`` afresh."""
        fresh = self.init_state(np.asarray(idx).size)
        parts = []
        for old, new in zip(state, fresh, strict=True):
            out = old.copy()
            out[idx] = new
            parts.append(out)
        return JumpState(*parts)

    def correct(
        self, state: JumpState, ob: ObserverState, angles: np.ndarray
    ) -> tuple[ObserverState, JumpState]:
        """The observer's prediction for this period corrected (module doc), given the measured
        tilt ``angles`` (B, 2) that the kernel will read; envs that start now (``ob.fresh``)
        start the bank afresh and keep their prediction."""
        assert ob.pred_x3 is not None, "the jump test runs on the extended-state observer"
        if state.sel.shape[0] != angles.shape[0]:
            raise ValueError(
                f"state: for {state.sel.shape[0]} envs, the observation has {angles.shape[0]}"
            )
        # a lost loop's estimate may overflow here: the guard at the end drops it
        with np.errstate(over="ignore", invalid="ignore"):
            return self._correct(state, ob, angles)

    def _correct(
        self, state: JumpState, ob: ObserverState, angles: np.ndarray
    ) -> tuple[ObserverState, JumpState]:
        assert ob.pred_x3 is not None
        W = self.window
        fresh = np.asarray(ob.fresh, dtype=bool)
        if fresh.any():
            state = self.restart(state, np.flatnonzero(fresh))
        live = ~fresh
        age = np.where(live, state.age + 1, 0)
        ax = np.arange(2)[None, :]
        p = np.stack([ob.pred_x1[:, :2], ob.pred_x2[:, :2], ob.pred_x3[:, :2]], axis=-1)
        off_m = np.einsum("aij,bakj->baki", self.Phi, state.off)  # the designs' prior offsets
        sel = state.sel
        # the jump test on the running design's innovations
        nu = angles - p[..., 0]
        hist = np.concatenate([nu[..., None], state.hist[..., :-1]], axis=-1)
        filled = np.minimum(state.filled + 1, W)
        T = self.T[ax, sel]  # (B, 2, W, W)
        num = np.einsum("bai,baim->bam", hist, T)
        den = self.den[ax, sel]
        lr = num**2 / (den * self.S[ax, sel][..., None])
        lr[np.arange(W) >= filled[..., None]] = 0.0
        m = np.argmax(lr, axis=-1)
        best = np.take_along_axis(lr, m[..., None], -1)[..., 0]
        fire = (best > self.threshold) & (age > W)[:, None] & (state.rate < self.max_rate)
        rate = np.where(live[:, None], self.forget * state.rate + (1 - self.forget) * fire,
                        state.rate)  # fmt: skip
        if fire.any():
            D = np.where(fire, np.take_along_axis(num / den, m[..., None], -1)[..., 0], 0.0)
            D = self.share * D
            p = p + D[..., None] * self.prior[ax, sel, m]
            hist = hist - D[..., None] * np.take_along_axis(T, m[..., None, None], -1)[..., 0]
        # the bank: each design's innovation, its average, the running design
        nu = angles - p[..., 0]
        nu_k = nu[..., None] - off_m[..., 0]
        r = np.minimum(nu_k**2 / self.S[None], self.clip)
        avg = np.where(live[:, None, None], self.forget * state.avg + (1 - self.forget) * r,
                       state.avg)  # fmt: skip
        ok = avg < self.kappa
        new = np.where(ok.any(-1), np.argmax(ok, axis=-1), np.argmin(avg, axis=-1))
        new = np.where(live[:, None], new, 0)
        switch = new != sel
        if switch.any():
            shift = np.where(switch[..., None], np.take_along_axis(
                off_m, new[..., None, None], 2)[:, :, 0], 0.0)  # fmt: skip
            p = p + shift
            off_m = off_m - shift[:, :, None]
            hist = np.where(switch[..., None], 0.0, hist)
            filled = np.where(switch, 0, filled)
            nu = angles - p[..., 0]
            nu_k = nu[..., None] - off_m[..., 0]
        L_s = self.L[ax, new]  # (B, 2, 3)
        step = L_s * nu[..., None]
        off = off_m + self.L[None] * nu_k[..., None] - step[:, :, None]
        p = p + ((L_s - self.L_kernel) * nu[..., None]) @ self.emulate.T
        p0 = np.stack([ob.pred_x1[:, :2], ob.pred_x2[:, :2], ob.pred_x3[:, :2]], axis=-1)
        sane = np.all(np.isfinite(p), axis=(1, 2)) & np.all(np.isfinite(off), axis=(1, 2, 3))
        sane &= np.all(np.abs(p[..., 1]) <= MAX_RATE, axis=1)
        keep = (live & sane)[:, None, None]
        p = np.where(keep, p, p0)
        x1, x2, x3 = ob.pred_x1.copy(), ob.pred_x2.copy(), ob.pred_x3.copy()
        x1[:, :2], x2[:, :2], x3[:, :2] = p[..., 0], p[..., 1], p[..., 2]
        new_state = JumpState(new, np.where(keep[..., None], off, 0.0), avg, hist, filled, age,
                              rate)  # fmt: skip
        if not sane.all():
            new_state = self.restart(new_state, np.flatnonzero(~sane))
        return ob._replace(pred_x1=x1, pred_x2=x2, pred_x3=x3), new_state
