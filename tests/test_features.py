"""The learner observation options (swm_baselines.features) and the training reward's torque-
rate penalty (issue 31): each feature against an independent computation, the memory's
restarts, the terminal observation, the penalty, the config's checks and an exact resume."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from swm_baselines.agents import Preprocess, PreprocessVecEnv
from swm_baselines.features import (
    ERROR_SCALE,
    FEATURES,
    INTEGRAL_SCALE,
    check_features,
    features_dim,
    find_integral,
)
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import make_controller
from swm_gym.envs.layout import layout
from swm_gym.envs.sb3 import SWMSB3VecEnv

ALL = tuple(FEATURES)
OBS = layout("full").dim


def _venv(n=3, steps=40, **kw):
    base = SWMSB3VecEnv(n, max_episode_steps=steps, action_mode="torque", **kw)
    base.seed_envs([11 + i for i in range(n)])
    return base


def _pre(base, features=ALL, kind="residual", tau=0.05):
    ctx = context_from_env(base.venv)
    res = ("pid-scheduled", 0.1) if kind == "residual" else (None, 0.0)
    return Preprocess(kind, ctx, 1, res[0], res[1], False, features, tau)


def test_check_features_names_the_problem():
    assert check_features(None, "ppo", False) == ()
    assert check_features(["feedforward"], "ppo", False) == ("feedforward",)
    with pytest.raises(ValueError, match="unknown \\['ff'\\]"):
        check_features(["ff"], "ppo", False)
    with pytest.raises(ValueError, match="names one twice"):
        check_features(["prev_action", "prev_action"], "ppo", False)
    with pytest.raises(ValueError, match="need a residual agent"):
        check_features(["base_action"], "ppo", False)
    with pytest.raises(ValueError, match="list of feature names"):
        check_features("feedforward", "ppo", False)
    assert features_dim(ALL) == 12


def test_each_feature_equals_its_independent_computation():
    base = _venv(observation_mode="full")
    pre = _pre(base)
    ctx = context_from_env(base.venv)
    ol = make_controller("ol", ctx)
    pid = make_controller("pid-scheduled", ctx)
    pid_state = pid.init_state(3)
    raw = base.reset().astype(np.float64)
    x, st = pre.reset(raw)
    tau, dt = 0.05, ctx.dt
    integral = dt * raw[:, [9, 10]]  # alpha_error, beta_error
    prev = np.zeros((3, 2))
    rng = np.random.default_rng(0)
    for _ in range(25):
        f = x[:, OBS:].astype(np.float64)
        np.testing.assert_allclose(f[:, 0:2], ol.act(raw, ())[0], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(f[:, 2:4], prev, atol=1e-7)
        np.testing.assert_allclose(f[:, 4:6], integral / (tau * ERROR_SCALE), rtol=1e-5)
        np.testing.assert_allclose(f[:, 6:8], [[ctx.spin_rate / 20.0, dt / 1e-3]] * 3, rtol=1e-6)
        base_a, pid_next = pid.act(raw, pid_state)
        np.testing.assert_allclose(f[:, 8:10], base_a, rtol=1e-6, atol=1e-7)
        integ = find_integral(pid_state)
        np.testing.assert_allclose(f[:, 10:12], integ / INTEGRAL_SCALE, rtol=1e-5, atol=1e-7)
        a = rng.uniform(-1, 1, (3, 2))
        applied, st = pre.action(a, st)
        np.testing.assert_allclose(applied, np.clip(base_a + 0.1 * a, -1, 1))
        prev, pid_state = applied, pid_next
        base.step_async(applied)
        raw = base.step_wait()[0].astype(np.float64)
        integral = np.exp(-dt / tau) * integral + dt * raw[:, [9, 10]]
        x, st = pre.step(raw, st)


def test_a_reset_restarts_the_memory_of_those_envs_only():
    base = _venv()
    pre = _pre(base, ("prev_action", "error_integral"), kind="ppo")
    raw = base.reset().astype(np.float64)
    x, st = pre.reset(raw)
    for _ in range(3):
        _, st = pre.action(np.full((3, 2), 0.5), st)
        raw = raw + 0.01
        x, st = pre.step(raw, st)
    x2, st2 = pre.reset(raw, st, np.array([1]))
    np.testing.assert_array_equal(x2[[0, 2]], x[[0, 2]])
    np.testing.assert_array_equal(x2[1, OBS : OBS + 2], 0.0)  # no previous action
    dt = context_from_env(base.venv).dt
    np.testing.assert_allclose(
        x2[1, OBS + 2 :], dt * raw[1, [9, 10]] / (0.05 * ERROR_SCALE), rtol=1e-5
    )
    assert st2.memory.started.tolist() == [True, False, True]


def test_terminal_observations_carry_the_features_of_the_terminal_step():
    base = _venv(steps=5)
    pre = _pre(base, ("error_integral", "prev_action"), kind="ppo")
    v = PreprocessVecEnv(base, pre)
    v.reset()
    for _ in range(5):
        v.step_async(np.full((3, 2), 0.2))
        before = v.state  # what step_wait starts from
        obs, _, dones, infos = v.step_wait()
    assert dones.all()
    for i in range(3):
        term = np.asarray(infos[i]["terminal_observation"], dtype=np.float64)
        want = pre.step(
            np.array([infos[j]["terminal_observation"][:OBS] for j in range(3)], np.float64),
            before,
        )[0][i]
        np.testing.assert_allclose(term, want, rtol=1e-6)
        assert term[OBS + 2 : OBS + 4].tolist() == pytest.approx([0.2, 0.2])  # not restarted
    assert np.all(obs[:, OBS + 2 :] == 0.0)  # the new episodes' have no previous action


def test_the_rate_penalty_is_the_action_rate_from_the_second_step_and_not_on_a_failure():
    a_seq = [np.full((2, 2), 0.1), np.full((2, 2), 0.4), np.array([[0.4, -0.6], [0.4, 0.4]])]
    rewards = {}
    for w in (0.0, 2.0):
        base = _venv(n=2)
        v = PreprocessVecEnv(base, _pre(base, (), kind="ppo"), rate_weight=w)
        v.reset()
        rewards[w] = []
        for a in a_seq:
            v.step_async(a)
            rewards[w].append(v.step_wait()[1].astype(np.float64))
    diff = np.array(rewards[0.0]) - np.array(rewards[2.0])
    want = [[0.0, 0.0], [2 * 0.09, 2 * 0.09], [2 * 0.5, 0.0]]
    np.testing.assert_allclose(diff, want, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="rate_weight"):
        PreprocessVecEnv(base, _pre(base, (), kind="ppo"), rate_weight=-1.0)


def test_no_rate_penalty_on_a_terminating_step():
    base = _venv(n=1, steps=2000)
    v = PreprocessVecEnv(base, _pre(base, (), kind="ppo"), rate_weight=10.0)
    v.reset()
    for k in range(2000):
        # the full torque about X drives the tilt out of the workspace; the Y entry's rate
        # is full-range every step (mean((a - a')^2) = 2)
        v.step_async(np.array([[1.0, (-1.0) ** k]]))
        _, r, d, infos = v.step_wait()
        if d[0]:
            assert infos[0]["termination"] > 0 and r[0] == -1.0
            return
        if k:
            assert r[0] < 1.0 - 10.0 * 2.0 + 1e-6
    raise AssertionError("5 N m held for 2 s did not leave the workspace")


def test_the_training_config_checks_the_features(tmp_path):
    from swm_baselines.train_config import load_config

    def cfg(extra: str):
        p = tmp_path / "c.yaml"
        p.write_text(f"SWM-v1:\n  agent: ppo\n{extra}")
        return load_config(p)[1]

    assert cfg("  features: [feedforward, prev_action]\n")["features"] == [
        "feedforward",
        "prev_action",
    ]
    with pytest.raises(ValueError, match="unknown \\['memory'\\]"):
        cfg("  features: [memory]\n")
    with pytest.raises(ValueError, match="need a residual agent"):
        cfg("  features: [base_integrator]\n")
    with pytest.raises(ValueError, match="integral_tau"):
        cfg("  integral_tau: 0\n")
    with pytest.raises(ValueError, match="rate_weight"):
        cfg("  rate_weight: -1\n")


def test_base_integrator_needs_a_base_with_an_integral():
    base = _venv()
    ctx = context_from_env(base.venv)
    with pytest.raises(ValueError, match="base_integrator needs"):
        Preprocess("residual", ctx, 1, "ol", 0.1, False, ("base_integrator",))


TINY = """
SWM-v1:
  agent: residual
  residual_base: pid-scheduled
  residual_scale: 0.1
  features: [feedforward, prev_action, error_integral, operating_point, base_action,
             base_integrator]
  rate_weight: 1.0
  env_kwargs: {disturbance: step, disturbance_max: 3.0}
  n_envs: 4
  n_timesteps: 3072
  n_steps: 128
  batch_size: 256
  n_epochs: 2
  policy_kwargs: {net_arch: [16, 16]}
  eval_freq: 1024
  eval_episodes: 1
  eval_scenario: clean_step_to_5deg
  checkpoint_freq: 1024
  tensorboard: false
  progress_bar: false
  seed: 3
"""


@pytest.mark.slow  # two tiny training runs and a resume
def test_a_run_with_features_resumes_exactly_and_its_agent_loads(tmp_path):
    import shutil

    import torch

    from swm_baselines.agents import load_agent
    from swm_baselines.train import train

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY)
    a, b = tmp_path / "a", tmp_path / "b"
    train(cfg, a, quiet=True)
    shutil.copytree(a, b)
    train(cfg, b, resume=b / "checkpoints" / "model_1024.pt", quiet=True)
    wa, wb = (torch.load(d / "model.pt", weights_only=True) for d in (a, b))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    meta = json.loads((a / "model.json").read_text())
    assert meta["features"][0] == "feedforward" and meta["observation_dim"] == OBS + 12
    agent = load_agent(str(a / "model.pt"))
    assert agent.pre.features.dim == 12


def test_every_shipped_training_config_loads_and_its_features_fit_its_kind():
    from pathlib import Path

    import yaml

    from swm_baselines.train_config import RESIDUAL_KINDS, TRAIN_ENV_IDS, load_config

    root = Path(__file__).resolve().parent.parent / "configs"
    n = 0
    for path in sorted(root.glob("*.yaml")):
        if not set(yaml.safe_load(path.read_text())) <= set(TRAIN_ENV_IDS):
            continue  # a sweep's config
        _, cfg = load_config(path)
        residual = cfg["agent"] in RESIDUAL_KINDS
        assert check_features(cfg["features"], cfg["agent"], residual) == tuple(cfg["features"])
        n += 1
    assert n >= 10


def test_the_base_acts_once_per_step_when_its_action_is_a_feature():
    base = _venv()
    pre = _pre(base, ("base_action",))
    calls = []
    act = pre.base.act
    object.__setattr__(pre.base, "act", lambda o, s: (calls.append(1), act(o, s))[1])
    raw = base.reset().astype(np.float64)
    x, st = pre.reset(raw)
    for _ in range(5):
        a, st = pre.action(np.zeros((3, 2)), st)
        np.testing.assert_allclose(a, np.clip(x[:, OBS:], -1, 1), atol=1e-6)  # the feature's
        base.step_async(a)
        x, st = pre.step(base.step_wait()[0].astype(np.float64), st)
    assert len(calls) == 6  # the reset's and one per step


def test_a_residual_on_the_orientation_only_observation():
    from swm_baselines.train_config import env_kwargs, load_config

    base = _venv(observation_mode="orientation")
    ctx = context_from_env(base.venv)
    feats = ("base_action", "base_integrator")
    pre = Preprocess("residual_orientation", ctx, 1, "pid-kalman-observer", 0.1, False, feats)
    assert pre.base is not None and pre.features.dim == 4
    x, _ = pre.reset(base.reset().astype(np.float64))
    assert x.shape == (3, layout("orientation").dim + 4)
    with pytest.raises(ValueError, match="observation_mode"):  # a full-state base on it
        Preprocess("residual_orientation", ctx, 1, "pid-kalman", 0.1, False)
    _, cfg = load_config(
        "configs/ppo_v1_residual.yaml",
        {"agent": "residual_orientation", "residual_base": "pid-kalman-observer"},
    )
    assert env_kwargs(cfg)["observation_mode"] == "orientation"


@pytest.mark.parametrize(
    "name", ["", "_residual", "_orientation", "_residual_orientation"], ids=lambda s: s or "full"
)
def test_the_v1_generalist_mixture_covers_the_suite_one_native_batch_per_part(name):
    """Issue 31: targets to +-18 deg and 18 deg steps from 0, both other spin levels, the
    0.25 ms period; each part one native batch of n_envs / parts, whose preprocessing
    observes that part's own operating point (spin command, control period)."""
    from pathlib import Path

    from swm_baselines.features import PERIOD_SCALE, SPIN_SCALE
    from swm_baselines.train import make_env
    from swm_baselines.train_config import load_config

    path = Path(__file__).resolve().parent.parent / "configs" / f"ppo_v1_generalist{name}.yaml"
    env_id, cfg = load_config(path)
    assert env_id == "SWM-v1" and "operating_point" in cfg["features"]
    mix = cfg["env_mixture"]
    assert max(m.get("target_max_deg", 0.0) for m in mix) >= 18.0
    assert any(m.get("init_tilt_deg") == 0.0 and m.get("target_max_deg", 0) >= 18 for m in mix)
    assert {m.get("spin_level") for m in mix} >= {None, 1, 2}
    assert any(m.get("control_period") == 0.00025 for m in mix)
    cfg = {**cfg, "n_envs": 2 * len(mix)}  # two envs per part keep the test short
    venv, chains = make_env(env_id, cfg, cfg["n_envs"], seed=3)
    try:
        assert len(chains) == len(mix) and all(c.base.num_envs == 2 for c in chains)
        obs = venv.reset()
        rates = set()
        for k, (m, c) in enumerate(zip(mix, chains, strict=True)):
            ctx = context_from_env(c.base.venv)
            assert ctx.dt == pytest.approx(m.get("control_period", 1e-3))
            want = [ctx.spin_rate / SPIN_SCALE, ctx.dt / PERIOD_SCALE]
            # operating_point is the last feature in these configs
            np.testing.assert_allclose(obs[2 * k : 2 * k + 2, -2:], [want, want], rtol=1e-6)
            rates.add(round(ctx.spin_rate, 3))
        assert len(rates) == 3  # 93.75, 187.5 and 375 rpm
    finally:
        venv.close()
