"""Compiled twin of :mod:`swm_gym.envs.reward`: the reward and termination stages of one env,
building blocks of the task step (envs.task_nb; physics.binding, "Compile time"). Each
function has its reference's name and formula, on one env's scalars (an array argument costs
the step a reference count per call); tests/test_reward.py checks them against it."""

from __future__ import annotations

import math

from numba import njit

from swm_gym.envs.reward import FAILURE_REWARD, Termination

__all__ = ["effort", "score", "step_reward", "termination", "tilt_error_deg", "tracking"]

# the causes as compile-time ints (numba freezes module globals)
_NONE = int(Termination.NONE)
_LEFT_WORKSPACE = int(Termination.LEFT_WORKSPACE)
_LOST_SYNC = int(Termination.LOST_SYNC)
_NON_FINITE = int(Termination.NON_FINITE)


@njit(cache=True, inline="always")
def tilt_error_deg(alpha, beta, alpha_d, beta_d):
    # one env's XYZ angles and target [rad]
    ea = alpha - alpha_d
    eb = beta - beta_d
    return math.degrees(math.sqrt(ea * ea + eb * eb))


@njit(cache=True)
def tracking(e, error_scale_deg):
    return 1.0 / (1.0 + (e / error_scale_deg) ** 2)


@njit(cache=True)
def effort(sum_sq, n_act, effort_weight):
    # sum_sq: the sum of the squared clipped action entries (accumulated as they are clipped)
    return -effort_weight * sum_sq / n_act


@njit(cache=True)
def termination(quat, omega, b, alpha, beta, lag, workspace, half_period):
    # env b of the batch's attitudes (B, 4) and body rates (B, 3); its angles and lag [rad]
    for i in range(4):
        if not math.isfinite(quat[b, i]):
            return _NON_FINITE
    for i in range(3):
        if not math.isfinite(omega[b, i]):
            return _NON_FINITE
    if abs(alpha) > workspace or abs(beta) > workspace:
        return _LEFT_WORKSPACE
    if abs(lag) > half_period:
        return _LOST_SYNC
    return _NONE


@njit(cache=True)
def step_reward(tracking_term, effort_term, code):
    return FAILURE_REWARD if code > 0 else tracking_term + effort_term


@njit(cache=True)
def score(
    alpha, beta, alpha_d, beta_d, sum_sq, n_act, quat, omega, b, lag, error_scale_deg,
    effort_weight, workspace, half_period,
):  # fmt: skip
    """Every stage of env b in order (reward.STAGES): (error [deg], tracking term, effort
    term, termination code, reward); the step calls this once."""
    e = tilt_error_deg(alpha, beta, alpha_d, beta_d)
    rt = tracking(e, error_scale_deg)
    re = effort(sum_sq, n_act, effort_weight)
    code = termination(quat, omega, b, alpha, beta, lag, workspace, half_period)
    return e, rt, re, code, step_reward(rt, re, code)
