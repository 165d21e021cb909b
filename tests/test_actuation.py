"""The actuation: the coil commands of the env's step (compiled, in envs.task_nb) against the
numpy reference envs.actuation.command_currents, in the torque and current modes."""

import math

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.control.context import context_from_env, spin_row_currents
from swm_gym.envs.actuation import action_from_torque, command_currents, torque_from_action
from swm_gym.physics.geometry import quat_to_matrix
from swm_gym.physics.torque import torque_matrix


def _theta(env, obs):
    lay = env.cfg.layout
    return math.atan2(obs[lay.index("sin_field")], obs[lay.index("cos_field")])


@pytest.mark.parametrize(
    ("mode", "allocator"), [("torque", "exact"), ("torque", "redistribute"), ("current", "exact")]
)
def test_the_step_commands_what_the_reference_commands(mode, allocator):
    env = gym.make("SWM-v0", action_mode=mode, allocator=allocator, disturbance=None).unwrapped
    obs, _ = env.reset(seed=4)
    p, cfg = env.nominal_params, env.cfg
    g = p.geometry
    ctx = context_from_env(env)
    rng = np.random.default_rng(1)
    saturated = steps = 0
    for _ in range(60):
        a = rng.uniform(-1.3, 1.3, cfg.action_dim) * (0.2 if mode == "torque" else 1.0)
        u_spin = spin_row_currents(ctx, np.array([_theta(env, obs)]))
        R = quat_to_matrix(env._task.state.quat.copy())  # the true pose the driver allocates at
        K = torque_matrix(R, g.stator_axes, g.rotor_axes, p.curve)
        want = command_currents(
            mode, a[None], u_spin, p.coils.u_sat, K=K, torque_scale=cfg.torque_scale,
            allocator=allocator, expand=env._task.consts.expand,
        )[0]  # fmt: skip
        obs, _, term, _, info = env.step(a)
        np.testing.assert_allclose(info["currents"], want, atol=2e-6)
        saturated += info["saturated_fraction"] > 0
        steps += 1
        if term:
            break
    assert steps > 20 and saturated > 0  # the bounds were exercised


def test_torque_actions_round_trip():
    T = np.array([[1.0, -2.0, 0.0], [9.0, 0.0, 0.0]])
    a = action_from_torque(T, 5.0)
    assert np.allclose(a, [[0.2, -0.4], [1.0, 0.0]])
    assert np.allclose(torque_from_action(a, 5.0)[0], T[0])


def test_bad_modes_are_named():
    with pytest.raises(ValueError, match="unknown action_mode"):
        command_currents("thrust", np.zeros((1, 2)), np.zeros((1, 10)), 1.0)
    with pytest.raises(ValueError, match="needs the torque matrix"):
        command_currents("torque", np.zeros((1, 2)), np.zeros((1, 10)), 1.0)
