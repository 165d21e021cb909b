"""External torque disturbances, seeded and batched (stator frame, N m).

Each episode draws the parameters of one disturbance *kind* from the env's own random
generator; the torque is then a closed-form function of time, evaluated in blocks, so that a
batch of B envs and B single envs see bit-identical torques. Kinds (``KINDS``):

- ``"step"``: the paper's case: a constant torque switched on at a random onset in
  [0.1, 0.5] of the episode, magnitude uniform in [0.5, 1] x bound, random axis;
- ``"multistep"``: piecewise constant, 5 random switching times, each level of random
  direction and magnitude up to the bound;
- ``"sinusoid"``: amplitude up to the bound, frequency log-uniform in ``freq_hz`` ([0.5, 20]
  Hz by default; the env option ``disturbance_freq_hz``), random phase and axis;
- ``"ou"``: band-limited noise, an Ornstein-Uhlenbeck process per axis (correlation time
  50 ms, stationary std bound/3) sampled exactly every 5 ms and linearly interpolated;
- ``"impulse"``: up to 5 rectangular 10 ms pulses at random times, random axis, magnitude up
  to the bound;
- ``"mixed"``: one of the above, uniformly at random, per episode.

The "random axis" lies in the stator XY plane by default (the inclination axes; a Z torque
would act on the spin) or anywhere with ``axes="xyz"``. Every torque is finally limited to
the bound in norm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swm_gym.envs.disturbances_nb import evaluate_rows, ou_knots, prepare_rows

__all__ = [
    "KINDS",
    "DisturbanceParams",
    "draw_disturbance",
    "evaluate_disturbance",
    "evaluate_disturbance_into",
]

KINDS = ("step", "multistep", "sinusoid", "ou", "impulse")
N_SEG = 5  # multistep segments / impulses
OU_DT = 5e-3
OU_TAU = 0.05
PULSE_WIDTH = 10e-3


@dataclass
class DisturbanceParams:
    """Per-env parameter arrays (batch-first); all kinds share one layout, zeros if unused."""

    onsets: np.ndarray  # (B, N_SEG) switching times of the piecewise-constant part [s]
    jumps: np.ndarray  # (B, N_SEG, 3) increments at those times [N m]
    sin_amp: np.ndarray  # (B, 3) [N m]
    sin_freq: np.ndarray  # (B,) [Hz]
    sin_phase: np.ndarray  # (B,) [rad]
    pulse_t: np.ndarray  # (B, N_SEG) pulse start times [s]
    pulse_v: np.ndarray  # (B, N_SEG, 3) [N m]
    ou: np.ndarray  # (B, n_knots, 3) knots every OU_DT [N m]
    bound: np.ndarray  # (B,) [N m]
    period: float = math.inf  # the timeline's length [s]: events and OU repeat after it

    @classmethod
    def zeros(cls, B: int, horizon: float) -> DisturbanceParams:
        n_knots = math.ceil(horizon / OU_DT) + 2
        return cls(
            onsets=np.full((B, N_SEG), np.inf),
            jumps=np.zeros((B, N_SEG, 3)),
            sin_amp=np.zeros((B, 3)),
            sin_freq=np.zeros(B),
            sin_phase=np.zeros(B),
            pulse_t=np.full((B, N_SEG), np.inf),
            pulse_v=np.zeros((B, N_SEG, 3)),
            ou=np.zeros((B, n_knots, 3)),
            bound=np.zeros(B),
            period=horizon,
        )


def _axis(rng: np.random.Generator, axes: str) -> np.ndarray:
    if axes == "xy":
        a = rng.uniform(0.0, 2 * math.pi)
        return np.array([math.cos(a), math.sin(a), 0.0])
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def draw_disturbance(
    P: DisturbanceParams,
    i: int,
    kind: str | None,
    rng: np.random.Generator,
    horizon: float,
    bound: float,
    axes: str = "xy",
    freq_hz: tuple[float, float] = (0.5, 20.0),
) -> str | None:
    """Fill row i of P with a fresh draw of ``kind`` (None: no disturbance). Returns the kind
    actually drawn (the one picked by "mixed")."""
    P.onsets[i] = np.inf
    P.jumps[i] = 0.0
    P.sin_amp[i] = 0.0
    P.sin_freq[i] = 0.0
    P.sin_phase[i] = 0.0
    P.pulse_t[i] = np.inf
    P.pulse_v[i] = 0.0
    P.ou[i] = 0.0
    P.bound[i] = bound
    if kind is None:
        return None
    if kind == "mixed":
        kind = KINDS[int(rng.integers(len(KINDS)))]
    if kind == "step":
        P.onsets[i, 0] = rng.uniform(0.1, 0.5) * horizon
        P.jumps[i, 0] = rng.uniform(0.5, 1.0) * bound * _axis(rng, axes)
    elif kind == "multistep":
        P.onsets[i] = np.sort(rng.uniform(0.0, horizon, N_SEG))
        prev = np.zeros(3)
        for k in range(N_SEG):
            level = rng.uniform(0.0, 1.0) * bound * _axis(rng, axes)
            P.jumps[i, k] = level - prev
            prev = level
    elif kind == "sinusoid":
        P.sin_amp[i] = rng.uniform(0.2, 1.0) * bound * _axis(rng, axes)
        P.sin_freq[i] = math.exp(rng.uniform(math.log(freq_hz[0]), math.log(freq_hz[1])))
        P.sin_phase[i] = rng.uniform(0.0, 2 * math.pi)
    elif kind == "ou":
        n = P.ou.shape[1]
        a = math.exp(-OU_DT / OU_TAU)
        sd = bound / 3.0
        x = rng.normal(0.0, sd, 3)
        if axes == "xy":
            x[2] = 0.0
        # the knots x_{k+1} = a x_k + sqrt(1 - a^2) sd z_k: the n draws z in one call (the same
        # stream as n calls of size 3), the recursion compiled (tests/test_fast_paths.py
        # checks it bit for bit against the loop it replaces)
        z = rng.normal(size=(n, 3))
        ou_knots(x, z, a, math.sqrt(1 - a * a) * sd, axes == "xy", P.ou[i])
    elif kind == "impulse":
        count = int(rng.integers(1, N_SEG + 1))
        P.pulse_t[i, :count] = np.sort(rng.uniform(0.0, horizon - PULSE_WIDTH, count))
        for k in range(count):
            P.pulse_v[i, k] = rng.uniform(0.5, 1.0) * bound * _axis(rng, axes)
    else:
        raise ValueError(f"disturbance: unknown kind {kind!r}; allowed: {[*KINDS, 'mixed']}")
    return kind


def evaluate_disturbance(P: DisturbanceParams, idx: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Torques of envs ``idx`` (k,) at times t (k, T) -> (k, T, 3) [N m], norm-limited.

    The timeline (the step, multistep and impulse events, the OU knots) is drawn over
    ``P.period`` (the env's ``horizon_steps``) and repeats after it, so an episode longer
    than the horizon keeps being disturbed the same way (the sinusoid runs on); within the
    period the torque is unchanged."""
    t_all = t
    t = np.mod(t, P.period) if math.isfinite(P.period) else t
    tt = t[..., None]  # (k, T, 1)
    on = P.onsets[idx][:, None, :]  # (k, 1, S)
    T = np.einsum("kts,ksc->ktc", (tt >= on).astype(float), P.jumps[idx])
    T += (
        P.sin_amp[idx][:, None, :]
        * np.sin(2 * math.pi * P.sin_freq[idx][:, None] * t_all + P.sin_phase[idx][:, None])[
            ..., None
        ]
    )
    pt = P.pulse_t[idx][:, None, :]
    active = ((tt >= pt) & (tt < pt + PULSE_WIDTH)).astype(float)
    T += np.einsum("kts,ksc->ktc", active, P.pulse_v[idx])
    ou = P.ou[idx]
    x = t / OU_DT
    j = np.clip(np.floor(x).astype(np.int64), 0, ou.shape[1] - 2)
    f = (x - j)[..., None]
    rows = np.arange(len(idx))[:, None]
    T += (1 - f) * ou[rows, j] + f * ou[rows, j + 1]
    n = np.linalg.norm(T, axis=-1, keepdims=True)
    b = P.bound[idx][:, None, None]
    return np.where(n > b, T * (b / np.maximum(n, 1e-300)), T)


def evaluate_disturbance_into(
    P: DisturbanceParams, idx: np.ndarray, t: np.ndarray, out: np.ndarray
) -> None:
    """:func:`evaluate_disturbance` (the reference) written into the rows ``idx`` (int64) of
    ``out`` (B, T, 3): the fast path of the envs' resets and block refills, bit for bit the
    same torques (the same operations in the same order; tests/test_fast_paths.py). The
    sinusoid's sine stays numpy's ``np.sin`` (a compiled ``sin`` may round differently from
    numpy's on some CPUs); the rest is compiled."""
    tm = np.empty(t.shape)
    arg = np.empty(t.shape)
    period = P.period if math.isfinite(P.period) else 0.0  # 0: no wrap
    if prepare_rows(P.sin_freq, P.sin_phase, P.sin_amp, idx, t, period, tm, arg):
        np.sin(arg, out=arg)
    else:
        arg = arg[:0]  # no sinusoid among idx: its term is + 0.0 * sin, nothing
    evaluate_rows(
        P.onsets, P.jumps, P.sin_amp, arg, P.pulse_t, P.pulse_v, P.ou, P.bound, idx, tm,
        OU_DT, PULSE_WIDTH, out,
    )  # fmt: skip
