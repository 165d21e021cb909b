"""Compiled twin of :mod:`swm_gym.envs.layout`: the signal vector and observation of one env
(``layout.signals``, ``layout.observe``), the encoder quantization and the sensor model (the
measured angles and their filtered-difference rates: docs/envs.md, "Sensors"), and the
sensing-latency ring, as ``inline="always"`` building blocks of the task step (envs.task_nb).
tests/test_env.py and tests/test_env_v1.py check them against the reference."""

from __future__ import annotations

import math

from numba import njit

from swm_gym.envs.layout import SIGNAL_INDEX, SIGNALS

__all__ = [
    "N_SIGNALS",
    "emit_delayed_obs",
    "measure_one",
    "observe_currents",
    "observe_one",
    "quantize",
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


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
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
