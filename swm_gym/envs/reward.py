"""Reward and termination of the SWM task, as named stages (the numpy reference).

One step scores the state it reaches, stage by stage (:data:`STAGES`; docs/envs.md, "Reward,
termination, info", shows :func:`stages_table`). The compiled step (envs.reward_nb, called by
envs.task_nb) transcribes each stage in a function of the same name, and tests/test_reward.py
checks the two against each other. Each module's :func:`score` runs the stages in order (the
step calls ``reward_nb.score`` once), so a new reward term is a function here and its twin
there, each used in its module's ``score`` and ``step_reward``: two places.

Termination causes (:class:`Termination`, shared by both) are checked in this order: a
non-finite state, a tilt beyond the workspace (either XYZ angle), a spin that has lost
synchronism with the switching field (the spin angle lags or leads the commanded one by more
than half an electrical period, pi / p).
"""

from __future__ import annotations

import enum

import numpy as np

__all__ = [
    "FAILURE_REWARD",
    "STAGES",
    "Termination",
    "effort",
    "score",
    "stages_table",
    "step_reward",
    "termination",
    "tilt_error_deg",
    "tracking",
]

FAILURE_REWARD = -1.0  # the reward of a step that terminates

# the stages in the order a step runs them: (function name, what it gives)
STAGES: tuple[tuple[str, str], ...] = (
    ("tilt_error_deg", "e = \\|(alpha, beta) - (alpha_d, beta_d)\\| [deg]"),
    ("tracking", "r_t = 1 / (1 + (e / error_scale_deg)^2), in (0, 1]"),
    ("effort", "r_e = -effort_weight mean(a^2) over the clipped action entries"),
    (
        "termination",
        "the first cause that holds (non_finite, left_workspace, lost_sync; then "
        "over_temperature with the thermal model), else 0",
    ),
    ("step_reward", "r = FAILURE_REWARD (-1) on a termination, else r_t + r_e"),
)


class Termination(enum.IntEnum):
    """Why an episode terminated (``info["termination"]``; 0: it did not)."""

    NONE = 0
    LEFT_WORKSPACE = 1  # |alpha| or |beta| > workspace_deg
    LOST_SYNC = 2  # |spin angle - commanded angle| > pi / p
    NON_FINITE = 3  # the attitude or the body rates are not finite
    OVER_TEMPERATURE = 4  # a coil pair passed the insulation limit (physics.thermal)


def tilt_error_deg(angles: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Tilt error [deg] of XYZ angles (..., >= 2) against targets (..., 2) [rad].

    Examples:
        >>> float(tilt_error_deg(np.radians([[3.0, 4.0]]), np.zeros((1, 2)))[0])
        5.0
    """
    d = np.asarray(angles)[..., :2] - np.asarray(target)
    return np.degrees(np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2))


def tracking(error_deg: np.ndarray, error_scale_deg: float) -> np.ndarray:
    """The tracking term 1 / (1 + (e / scale)^2): 1 on target, 0.5 at e = scale.

    Examples:
        >>> float(tracking(np.array(0.5), 0.5))
        0.5
    """
    return 1.0 / (1.0 + (np.asarray(error_deg) / error_scale_deg) ** 2)


def effort(actions: np.ndarray, effort_weight: float) -> np.ndarray:
    """The effort term -weight * mean(a^2) of actions (..., n_act), clipped to [-1, 1] first
    (the env clips them so)."""
    a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
    return -effort_weight * (a * a).sum(axis=-1) / a.shape[-1]


def termination(
    quat: np.ndarray,
    omega: np.ndarray,
    angles: np.ndarray,
    sync_lag: np.ndarray,
    workspace: float,
    half_period: float,
) -> np.ndarray:
    """The :class:`Termination` code (int64, per env) of states quat (B, 4), omega (B, 3), XYZ
    angles (B, >= 2) [rad] and spin lags (B,) [rad], with the workspace bound [rad] and the
    synchronism bound pi / p [rad]."""
    quat, omega, angles = np.asarray(quat), np.asarray(omega), np.asarray(angles)
    finite = np.isfinite(quat).all(axis=-1) & np.isfinite(omega).all(axis=-1)
    out_ws = (np.abs(angles[..., 0]) > workspace) | (np.abs(angles[..., 1]) > workspace)
    lost = np.abs(np.asarray(sync_lag)) > half_period
    code = np.where(lost, Termination.LOST_SYNC, Termination.NONE)
    code = np.where(out_ws, Termination.LEFT_WORKSPACE, code)
    return np.where(~finite, Termination.NON_FINITE, code).astype(np.int64)


def step_reward(tracking_term: np.ndarray, effort_term: np.ndarray, code: np.ndarray) -> np.ndarray:
    """The step's reward: FAILURE_REWARD where ``code`` is a termination, else the sum of the
    terms."""
    return np.where(np.asarray(code) > 0, FAILURE_REWARD, tracking_term + effort_term)


def score(
    angles: np.ndarray,
    target: np.ndarray,
    actions: np.ndarray,
    quat: np.ndarray,
    omega: np.ndarray,
    sync_lag: np.ndarray,
    error_scale_deg: float,
    effort_weight: float,
    workspace: float,
    half_period: float,
) -> dict[str, np.ndarray]:
    """Every stage in order for a batch (the reference of ``reward_nb.score``): the error, the
    tracking and effort terms, the termination code and the reward, by stage name.

    Examples:
        >>> import math
        >>> out = score(np.radians([[0.3, 0.4]]), np.zeros((1, 2)), np.zeros((1, 2)),
        ...             np.array([[1.0, 0, 0, 0]]), np.zeros((1, 3)), np.zeros(1),
        ...             0.5, 0.05, math.radians(20), math.pi / 4)
        >>> names = ("tilt_error_deg", "tracking", "step_reward")
        >>> tuple(round(float(out[name][0]), 3) for name in names)
        (0.5, 0.5, 0.5)
    """
    e = tilt_error_deg(angles, target)
    rt = tracking(e, error_scale_deg)
    re = effort(actions, effort_weight)
    code = termination(quat, omega, angles, sync_lag, workspace, half_period)
    return {
        "tilt_error_deg": e,
        "tracking": rt,
        "effort": re,
        "termination": code,
        "step_reward": step_reward(rt, re, code),
    }


def stages_table() -> str:
    """The Markdown table of the stages (docs/envs.md) and of the termination codes."""
    rows = ["| stage | gives |", "|---|---|"]
    rows += [f"| `{name}` | {what} |" for name, what in STAGES]
    rows += ["", "| code | cause |", "|---|---|"]
    rows += [
        f"| {int(t)} | " + ("not terminated |" if t == 0 else f"`{t.name.lower()}` |")
        for t in Termination
    ]
    return "\n".join(rows)
