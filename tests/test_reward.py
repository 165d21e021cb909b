"""Reward and termination: the compiled stages (envs.reward_nb) against their numpy reference
(envs.reward), stage by stage and through the env's own step."""

import math

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.envs import reward, reward_nb
from swm_gym.envs.gym_envs import true_state
from swm_gym.envs.layout import TERMINATION_NAMES


def test_every_stage_has_its_compiled_twin_by_name():
    for name in [n for n, _ in reward.STAGES] + ["score"]:
        assert callable(getattr(reward, name)), name
        assert callable(getattr(reward_nb, name)), name
    # over_temperature: set by the thermal model after the stages (envs.task_nb)
    assert TERMINATION_NAMES == (
        "", "left_workspace", "lost_sync", "non_finite", "over_temperature"
    )  # fmt: skip
    assert [int(t) for t in reward.Termination] == [0, 1, 2, 3, 4]


def test_the_compiled_stages_equal_the_reference():
    rng = np.random.default_rng(5)
    for _ in range(200):
        es = rng.normal(0, 0.1, 6)
        target = rng.normal(0, 0.05, 2)
        scale = float(rng.uniform(0.05, 1.0))
        e = reward_nb.tilt_error_deg(es[0], es[1], target[0], target[1])
        assert e == pytest.approx(float(reward.tilt_error_deg(es[None], target[None])[0]), 1e-14)
        assert reward_nb.tracking(e, scale) == pytest.approx(
            float(reward.tracking(e, scale)), 1e-15
        )
        a = rng.uniform(-1.5, 1.5, 2)
        clipped = np.clip(a, -1, 1)
        got = reward_nb.effort(float((clipped**2).sum()), 2, 0.05)
        assert got == pytest.approx(float(reward.effort(a[None], 0.05)[0]), 1e-15)


@pytest.mark.parametrize(
    ("quat", "angles", "lag", "code"),
    [
        ([1.0, 0, 0, 0], [0.1, 0.1], 0.0, reward.Termination.NONE),
        ([1.0, 0, 0, 0], [0.5, 0.0], 0.0, reward.Termination.LEFT_WORKSPACE),
        ([1.0, 0, 0, 0], [0.0, -0.5], 0.0, reward.Termination.LEFT_WORKSPACE),
        ([1.0, 0, 0, 0], [0.0, 0.0], -1.0, reward.Termination.LOST_SYNC),
        ([1.0, 0, 0, 0], [0.5, 0.0], 1.0, reward.Termination.LEFT_WORKSPACE),  # first cause
        ([math.nan, 0, 0, 0], [0.5, 0.0], 1.0, reward.Termination.NON_FINITE),
    ],
)
def test_termination_causes_in_order(quat, angles, lag, code):
    ws, half = math.radians(20), math.pi / 4
    q, om, es = np.array(quat), np.zeros(3), np.array([*angles, 0, 0, 0, 0])
    assert reward_nb.termination(q[None], om[None], 0, es[0], es[1], lag, ws, half) == code
    ref = reward.termination(q[None], om[None], es[None], np.array([lag]), ws, half)
    assert ref[0] == code
    r = reward_nb.step_reward(0.9, -0.01, int(code))
    assert r == (reward.FAILURE_REWARD if code else 0.9 - 0.01)
    assert r == reward.step_reward(0.9, -0.01, int(code))
    got = reward_nb.score(*es[:2], 0.0, 0.0, 0.5, 2, q[None], om[None], 0, lag, 0.5, 0.05, ws, half)
    assert got[3] == code and got[4] == (reward.FAILURE_REWARD if code else got[1] - 0.0125)


@pytest.mark.parametrize("env_id", ["SWM-v1", "SWM-v0"])
def test_the_env_step_scores_as_the_reference(env_id):
    """The reward and termination of real steps, recomputed from the true state by the numpy
    stages: the same to rounding (a sign or a weight error in either fails)."""
    env = gym.make(env_id, disturbance="step", disturbance_max=0.5).unwrapped
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    cfg = env.cfg
    seen = 0
    for _ in range(300):
        a = rng.uniform(-1.3, 1.3, 2)
        _, r, term, _, info = env.step(a)
        ts = true_state(env)
        base = env._task
        ref = reward.score(
            ts.euler, ts.target, a[None], base.state.quat, base.state.omega,
            np.array([info["sync_lag"]]), cfg.error_scale_deg, cfg.effort_weight,
            math.radians(cfg.workspace_deg), math.pi / base.sym.p,
        )  # fmt: skip
        assert info["tilt_error_deg"] == pytest.approx(float(ref["tilt_error_deg"][0]), 1e-12)
        assert info["reward_tracking"] == pytest.approx(float(ref["tracking"][0]), rel=1e-12)
        assert info["reward_effort"] == pytest.approx(float(ref["effort"][0]), rel=1e-12)
        assert info["termination"] == ref["termination"][0]
        assert r == pytest.approx(float(ref["step_reward"][0]), rel=1e-12)
        seen += 1
        if term:
            break
    assert seen > 10
