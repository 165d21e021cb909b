"""Compiled twin of :mod:`swm_gym.envs.reward`: the reward and termination stages of one env,
``inline="always"`` building blocks of the task step (envs.task_nb). Each function has its
reference's name and formula; tests/test_reward.py checks them against it."""

from __future__ import annotations

import math

from numba import njit

from swm_gym.envs.reward import FAILURE_REWARD, Termination

__all__ = ["effort", "step_reward", "termination", "tilt_error_deg", "tracking"]

# the causes as compile-time ints (numba freezes module globals)
_NONE = int(Termination.NONE)
_LEFT_WORKSPACE = int(Termination.LEFT_WORKSPACE)
_LOST_SYNC = int(Termination.LOST_SYNC)
_NON_FINITE = int(Termination.NON_FINITE)


@njit(cache=True, inline="always")
def tilt_error_deg(es, target):
    # es: (alpha, beta, ...) of one env, target (2,) [rad]
    ea = es[0] - target[0]
    eb = es[1] - target[1]
    return math.degrees(math.sqrt(ea * ea + eb * eb))


@njit(cache=True, inline="always")
def tracking(e, error_scale_deg):
    return 1.0 / (1.0 + (e / error_scale_deg) ** 2)


@njit(cache=True, inline="always")
def effort(sum_sq, n_act, effort_weight):
    # sum_sq: the sum of the squared clipped action entries (accumulated as they are clipped)
    return -effort_weight * sum_sq / n_act


@njit(cache=True, inline="always")
def termination(quat, omega, es, lag, workspace, half_period):
    for i in range(4):
        if not math.isfinite(quat[i]):
            return _NON_FINITE
    for i in range(3):
        if not math.isfinite(omega[i]):
            return _NON_FINITE
    if abs(es[0]) > workspace or abs(es[1]) > workspace:
        return _LEFT_WORKSPACE
    if abs(lag) > half_period:
        return _LOST_SYNC
    return _NONE


@njit(cache=True, inline="always")
def step_reward(tracking_term, effort_term, code):
    return FAILURE_REWARD if code > 0 else tracking_term + effort_term
