"""Compiled twin of :mod:`swm_gym.envs.layout`: the signal vector and observation of one env
(``layout.signals``, ``layout.observe``), the encoder quantization and the sensor model (the
measured angles and their filtered-difference rates: docs/envs.md, "Sensors"), and the
sensing-latency ring, as building blocks of the task step (envs.task_nb; which are inlined:
physics.binding, "Compile time"),
and :func:`task_observe`, the observation of the current state (a reset's).
tests/test_env.py and tests/test_env_v1.py check them against the reference."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swm_gym.envs.layout import SIGNAL_INDEX, SIGNALS
from swm_gym.envs.spin_schedule_nb import commanded_at, row_at
from swm_gym.envs.task_arrays import Drive, Plant, Target, TaskConsts, TaskState
from swm_gym.physics.binding import flat_bounds
from swm_gym.physics.geometry_nb import euler6

__all__ = [
    "N_SIGNALS",
    "emit_delayed_obs",
    "measure_one",
    "observe_currents",
    "observe_one",
    "quantize",
    "target_at",
    "task_observe",
]

N_SIGNALS = len(SIGNALS)


# signal slots (compile-time constants, derived from the declared layout)
_ALPHA, _BETA = SIGNAL_INDEX["alpha"], SIGNAL_INDEX["beta"]
_ADOT, _BDOT, _SPIN = SIGNAL_INDEX["alpha_dot"], SIGNAL_INDEX["beta_dot"], SIGNAL_INDEX["spin_rate"]
_SG, _CG = SIGNAL_INDEX["sin_gamma"], SIGNAL_INDEX["cos_gamma"]
_AT, _BT = SIGNAL_INDEX["alpha_target"], SIGNAL_INDEX["beta_target"]
_AE, _BE = SIGNAL_INDEX["alpha_error"], SIGNAL_INDEX["beta_error"]
_SF, _CF = SIGNAL_INDEX["sin_field"], SIGNAL_INDEX["cos_field"]
_AM, _BM = SIGNAL_INDEX["alpha_meas"], SIGNAL_INDEX["beta_meas"]
_SGM, _CGM = SIGNAL_INDEX["sin_gamma_meas"], SIGNAL_INDEX["cos_gamma_meas"]
_AME, _BME = SIGNAL_INDEX["alpha_meas_error"], SIGNAL_INDEX["beta_meas_error"]


@njit(cache=True)
def observe_one(c, es, target, noise, field, sig, obs, q):
    # the signal vector (envs.layout.signals), then the mode's entries gathered and clipped
    sig[_ALPHA] = es[0]
    sig[_BETA] = es[1]
    sig[_ADOT] = es[3]
    sig[_BDOT] = es[4]
    sig[_SPIN] = es[5]
    sig[_SG] = math.sin(es[2])
    sig[_CG] = math.cos(es[2])
    sig[_AT] = target[0]
    sig[_BT] = target[1]
    sig[_AE] = es[0] - target[0]
    sig[_BE] = es[1] - target[1]
    sig[_SF] = math.sin(field)
    sig[_CF] = math.cos(field)
    a = quantize(es[0] + noise[0], q)
    b = quantize(es[1] + noise[1], q)
    g = quantize(es[2] + noise[2], q)
    sig[_AM] = a
    sig[_BM] = b
    sig[_SGM] = math.sin(g)
    sig[_CGM] = math.cos(g)
    sig[_AME] = a - target[0]
    sig[_BME] = b - target[1]
    high = c.obs_high
    n = c.obs_src.shape[0]
    for i in range(n):
        v = sig[c.obs_src[i]]
        if not math.isfinite(v):  # a non-finite state (it terminates): a finite, in-space obs
            v = 0.0
        obs[i] = min(max(v, -high[i]), high[i])


@njit(cache=True)
def observe_currents(c, cur, obs):
    # the coil currents after the signals (layout: the ``coil_current_j`` entries)
    n = c.obs_src.shape[0]
    high = c.obs_high
    for j in range(cur.shape[0]):
        v = cur[j]
        if not math.isfinite(v):
            v = 0.0
        obs[n + j] = min(max(v, -high[n + j]), high[n + j])


@njit(cache=True, inline="always")
def quantize(x, q):
    # an encoder of resolution q reads the nearest multiple of q (q = 0: exact)
    if q > 0.0:
        return q * math.floor(x / q + 0.5)
    return x


@njit(cache=True)
def measure_one(c, st, b, es, noise, update, init, m):
    """The sensor model (docs/envs.md, "Sensors"): m[:3] the measured angles (true + noise,
    quantized), m[3:] the rates, the first-order low-pass of the measured angles' difference
    (gamma's wrapped to one turn); ``update`` advances the filter one tick, ``init`` starts
    it at the true rates (the filter has settled during the spin-up)."""
    for i in range(3):
        m[i] = quantize(es[i] + noise[i], c.enc_q)
    if init:
        for i in range(3):
            st.sens_prev[b, i] = m[i]
            st.sens_rate[b, i] = es[3 + i]
    elif update:
        for i in range(3):
            d = m[i] - st.sens_prev[b, i]
            if i == 2:
                d = (d + math.pi) % (2.0 * math.pi) - math.pi
            st.sens_rate[b, i] += c.rate_alpha * (d / c.dt - st.sens_rate[b, i])
            st.sens_prev[b, i] = m[i]
    for i in range(3):
        m[3 + i] = st.sens_rate[b, i]
        noise[i] = 0.0


@njit(cache=True)
def emit_delayed_obs(c, st, b, k, fresh, obs):
    # with sensing latency the policy gets the observation of tick k - sense_delay (the ring
    # holds the reset observation before that); ``fresh`` is this tick's
    D = c.sense_delay + 1
    slot = st.obs_hist[b, k % D]
    for i in range(obs.shape[0]):
        slot[i] = fresh[i]
    old = st.obs_hist[b, (k + 1) % D]
    for i in range(obs.shape[0]):
        obs[i] = old[i]


@njit(cache=True)
def target_at(tg, b, t, out):
    # the target angles of env b at time t (Target: amp sin(2 pi freq t + phase))
    for i in range(2):
        out[i] = tg.amp[b, i] * math.sin(2.0 * math.pi * tg.freq[b, i] * t + tg.phase[b, i])


@njit(cache=True)
def _observe_all(c, st, plant, tg, drive, obs_out, spin_cmd_out, idx, init):
    R = np.empty((3, 3))
    target = np.empty(2)
    noise = np.empty(3)
    m = np.empty(6)
    sig = np.empty(N_SIGNALS)
    n_rows = c.rows.shape[0]
    for b in idx:
        euler6(st.quat[b], st.omega[b], R, st.euler[b])
        k = st.k[b]
        target_at(tg, b, k * c.dt, target)
        j = k - st.block_start[b]
        for i in range(3):
            noise[i] = drive.noise_block[b, j, i] * plant.noise_sd[b]
        row = row_at(c, st, b, k) % n_rows
        field = c.theta1 + row * c.estep
        if c.measured_state:
            measure_one(c, st, b, st.euler[b], noise, False, init, m)
            observe_one(c, m, target, noise, field, sig, obs_out[b], 0.0)
        else:
            observe_one(c, st.euler[b], target, noise, field, sig, obs_out[b], c.enc_q)
        if c.obs_currents:
            observe_currents(c, st.coil_i[b], obs_out[b])
        spin_cmd_out[b] = commanded_at(c, st, b, k)[1]


# task_observe's flat arguments: consts, state, plant, target, drive, then obs, spin_cmd, idx,
# init (numba types flat arrays in C, a NamedTuple argument in Python)
_J0, _J1, _J2, _J3, _J4, _J5 = flat_bounds(0, TaskConsts, TaskState, Plant, Target, Drive)
_J6, _J7, _J8 = _J5 + 1, _J5 + 2, _J5 + 3


@njit(cache=True)
def _observe_flat(*args):
    _observe_all(
        TaskConsts(*args[_J0:_J1]),
        TaskState(*args[_J1:_J2]),
        Plant(*args[_J2:_J3]),
        Target(*args[_J3:_J4]),
        Drive(*args[_J4:_J5]),
        args[_J5],
        args[_J6],
        args[_J7],
        args[_J8],
    )


def task_observe(c, st, plant, tg, drive, obs_out, spin_cmd_out, idx, init=False) -> None:
    """Observations of the envs ``idx`` (int64 array) of the current state into the rows
    ``idx`` of ``obs_out`` (B, nobs), their Euler state into ``st.euler`` and their commanded
    spin rate into ``spin_cmd_out`` (B,); ``init`` (at a reset) starts the sensor model's rate
    filter of those envs."""
    _observe_flat(*c, *st, *plant, *tg, *drive, obs_out, spin_cmd_out, idx, bool(init))
