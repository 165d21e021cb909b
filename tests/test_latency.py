"""Actuation and sensing latency, encoder quantization (TaskConfig.actuation_delay,
sensing_delay, encoder_resolution_deg; docs/envs.md "Latency and sensors")."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from swm_gym.envs.config import TaskConfig
from swm_gym.envs.task import SWMBatch
from swm_gym.physics.dynamics_nb import rk4_period


def _run(actions, seed=7, **kw):
    env = gym.make("SWM-v0", disturbance="mixed", disturbance_max=0.2, **kw)
    obs = [env.reset(seed=seed)[0]]
    infos = []
    for a in actions:
        o, _, term, _, info = env.step(a)
        obs.append(o)
        infos.append(info)
        assert not term
    return np.array(obs), infos


@pytest.mark.parametrize(
    "kw",
    [{}, {"action_mode": "current"}, {"observation_mode": "orientation"}, {"coil_dynamics": True}],
)
@pytest.mark.parametrize("k", [1, 3])
def test_actuation_latency_shifts_the_actions_by_exactly_k_periods(kw, k):
    """Delay k with actions a_t is, bit for bit, no delay with a_{t-k} (zeros before)."""
    rng = np.random.default_rng(0)
    dim = 5 if kw.get("action_mode") == "current" else 2
    a = rng.uniform(-0.3, 0.3, (60, dim)).astype(np.float32)
    shifted = np.concatenate([np.zeros((k, dim), np.float32), a[:-k]])
    o_delay, _ = _run(a, actuation_delay=k, **kw)
    o_ref, _ = _run(shifted, **kw)
    assert np.array_equal(o_delay, o_ref)
    o_now, _ = _run(a, **kw)
    assert not np.array_equal(o_delay, o_now)  # the delay does something


@pytest.mark.parametrize("mode", ["full", "orientation"])
@pytest.mark.parametrize("k", [1, 4])
def test_sensing_latency_shifts_the_observations_by_exactly_k_periods(mode, k):
    """The plant is the same; the observation at t is the undelayed one at t - k (the reset
    observation before that); the info (truth) is not delayed."""
    rng = np.random.default_rng(1)
    a = rng.uniform(-0.3, 0.3, (50, 2)).astype(np.float32)
    o_delay, i_delay = _run(a, sensing_delay=k, observation_mode=mode)
    o_ref, i_ref = _run(a, observation_mode=mode)
    assert np.array_equal(o_delay[k:], o_ref[:-k])
    assert np.array_equal(o_delay[:k], np.repeat(o_ref[:1], k, axis=0))
    for x, y in zip(i_delay, i_ref, strict=True):
        assert x["tilt_error_deg"] == y["tilt_error_deg"]


def test_fractional_actuation_latency_switches_at_the_substep():
    """actuation_delay 0.5 at 4 substeps: the first 2 substeps of each period keep the
    previous period's currents; reproduced with the plain integrator in two pieces."""
    cfg = TaskConfig(action_mode="current", actuation_delay=0.5, disturbance=None)
    assert cfg.actuation_split == (0, cfg.n_sub // 2)
    task = SWMBatch(cfg, 1)
    task.reset(np.array([0]), [3])
    c = task.consts
    p = cfg.params
    from swm_gym.physics.torque_nb import kernel_params

    kp = kernel_params(p)
    rng = np.random.default_rng(2)
    prev = task.state.cmd_prev.copy()
    h = cfg.control_period / cfg.n_sub
    n1 = cfg.actuation_split[1]
    for _ in range(20):
        q, w = task.state.quat.copy(), task.state.omega.copy()
        a = rng.uniform(-0.3, 0.3, (1, 5))
        out = task.step(a)
        cur = out.currents.copy()
        args = (np.zeros((1, 3)), p.rotor.inertia[None], p.rotor.friction_axes[None], np.ones(1))
        rk4_period(q, w, prev, args[0], *args[1:], kp, n1, n1 * h)
        rk4_period(q, w, cur, args[0], *args[1:], kp, c.n_sub - n1, (c.n_sub - n1) * h)
        np.testing.assert_allclose(task.state.quat, q, rtol=0, atol=1e-13)
        np.testing.assert_allclose(task.state.omega, w, rtol=0, atol=1e-10)
        prev = cur


def test_encoder_quantization_reads_multiples_of_the_resolution():
    res = 0.05
    cfg = TaskConfig(
        observation_mode="orientation", sensor_noise_deg=0.0, encoder_resolution_deg=res
    )
    task = SWMBatch(cfg, 2)
    task.reset(np.arange(2), [1, 2])
    lay = cfg.layout
    q = math.radians(res)
    for _ in range(10):
        out = task.step(np.zeros((2, 2)))
        for name in ("alpha_meas", "beta_meas"):
            v = out.obs[:, lay.index(name)] / q
            assert np.allclose(v, np.round(v), atol=1e-9)
        true = task.true_state().euler[:, 0]
        assert np.all(np.abs(out.obs[:, lay.index("alpha_meas")] - true) <= q / 2 + 1e-12)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"actuation_delay": -1}, "actuation_delay"),
        ({"actuation_delay": 33}, "actuation_delay"),
        ({"actuation_delay": float("nan")}, "actuation_delay"),
        ({"sensing_delay": 1.5}, "sensing_delay"),
        ({"sensing_delay": -2}, "sensing_delay"),
        ({"encoder_resolution_deg": -0.1}, "encoder_resolution_deg"),
        ({"action_mode": "voltage"}, "coil_dynamics"),
        ({"spin_up": "magic"}, "spin_up"),
    ],
)
def test_bad_latency_and_sensor_options_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        TaskConfig(**kw)


def test_latency_state_is_checkpointed():
    """get_state/set_state carry the latency rings: a restored env continues identically."""
    from swm_gym.envs.gym_envs import SWMVectorEnv

    env = SWMVectorEnv(num_envs=2, actuation_delay=2.5, sensing_delay=2, coil_dynamics=True)
    env.reset(seed=5)
    rng = np.random.default_rng(3)
    for _ in range(10):
        env.step(rng.uniform(-0.5, 0.5, (2, 2)).astype(np.float32))
    saved = env.get_state()
    a = rng.uniform(-0.5, 0.5, (10, 2, 2)).astype(np.float32)
    first = [env.step(x)[0] for x in a]
    env.set_state(*saved)
    again = [env.step(x)[0] for x in a]
    assert np.array_equal(np.array(first), np.array(again))
