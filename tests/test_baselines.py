"""RL baselines: config validation, a tiny end-to-end training run with resume, the shipped
agents (deterministic evaluation), bad model files."""

import json
import shutil

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from swm_baselines.agents import Preprocess, load_agent, pretrained_names
from swm_baselines.train import load_config, train
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import make_controller
from swm_gym.experiments.harness import Scenario, evaluate, make_policies

TINY = """
SWM-v0:
  agent: {agent}
  frame_stack: {stack}
  n_envs: 4
  n_timesteps: {steps}
  n_steps: 128
  batch_size: 256
  n_epochs: 2
  policy_kwargs: {{net_arch: [32, 32]}}
  eval_freq: 512
  eval_episodes: 2
  eval_scenario: clean_step_to_5deg
  checkpoint_freq: 512
  seed: 7
"""

SHORT = Scenario(name="short", env_kwargs={"disturbance": "mixed"}, episode_steps=150,
                 steady_window_s=0.05)  # fmt: skip


def _cfg(tmp_path, agent="residual", stack=1, steps=1024):
    p = tmp_path / f"{agent}.yaml"
    p.write_text(TINY.format(agent=agent, stack=stack, steps=steps))
    return p


def test_config_rejects_unknown_keys_and_bad_values(tmp_path):
    env_id, cfg = load_config("configs/ppo_swm.yaml")
    assert env_id == "SWM-v0" and cfg["agent"] == "ppo" and cfg["n_timesteps"] == 6_000_000
    bad = tmp_path / "bad.yaml"
    bad.write_text("SWM-v0:\n  agent: ppo\n  learning_rat: 0.1\n")
    with pytest.raises(ValueError, match="unknown key"):
        load_config(bad)
    bad.write_text("SWM-v0:\n  agent: sac\n")
    with pytest.raises(ValueError, match="agent must be one of"):
        load_config(bad)
    bad.write_text("SWM-v0:\n  n_envs: 3\n  n_steps: 10\n  batch_size: 7\n")
    with pytest.raises(ValueError, match="batch_size must divide"):
        load_config(bad)
    bad.write_text("SWM-v0:\n  env_kwargs: {observation_mode: full}\n")
    with pytest.raises(ValueError, match="set by the agent kind"):
        load_config(bad)
    bad.write_text("CartPole-v1:\n  agent: ppo\n")
    with pytest.raises(ValueError, match="unknown env id"):
        load_config(bad)


def test_preprocess_residual_and_frame_stack():
    import gymnasium as gym

    env = gym.make("SWM-v0", disturbance=None)
    ctx = context_from_env(env)
    obs, _ = env.reset(seed=0)
    pre = Preprocess("residual", ctx, 1, "pid", 0.1)
    pid = make_controller("pid", ctx)
    _, s = pre.reset(obs[None])
    a_pre, s = pre.action(np.zeros((1, 2)), s)
    assert np.allclose(a_pre, pid.act(obs[None], pid.init_state(1))[0])
    from swm_gym.envs.layout import layout

    nrm = Preprocess("ppo", ctx, normalize_obs=True)
    x, _ = nrm.reset(obs[None])
    assert np.allclose(x, obs[None] / layout("full").scale, rtol=1e-6)
    assert np.allclose(  # the layout's scales are the ones the shipped agents trained with
        layout("full").scale, [0.1, 0.1, 5, 5, 20, 1, 1, 0.1, 0.1, 0.1, 0.1, 1, 1]
    )
    st = Preprocess("orientation", ctx, frame_stack=3)
    o1, o2 = np.ones((2, 4)), 2 * np.ones((2, 4))
    x, s = st.reset(o1)
    assert np.array_equal(x, np.ones((2, 12)))
    x, s = st.step(o2, s)
    assert np.array_equal(x[:, :8], np.ones((2, 8))) and np.array_equal(x[:, 8:], o2)
    x, s = st.reset(3 * np.ones((2, 4)), s, np.array([1]))  # env 1 restarts, env 0 keeps its
    assert np.array_equal(x[1], 3 * np.ones(12)) and np.array_equal(x[0, 8:], o2[0])


@pytest.mark.slow  # end-to-end (make test-fast skips it; CI runs it)
def test_tiny_training_run_checkpoints_and_resume(tmp_path):
    cfg = _cfg(tmp_path, "orientation", stack=2, steps=1024)
    out = tmp_path / "run"
    res = train(cfg, out, quiet=True)
    assert res["timesteps"] >= 1024 and 0 < res["env_share"] < 1
    for f in ("model.zip", "model.json", "progress.csv", "evaluations.csv"):
        assert (out / f).exists(), f
    rows = (out / "evaluations.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,") and len(rows) >= 3
    meta = json.loads((out / "model.json").read_text())
    assert meta["kind"] == "orientation" and meta["observation_dim"] == 20
    ckpt = out / "checkpoints" / "model_512.zip"
    assert ckpt.exists() and ckpt.with_suffix(".json").exists()
    # resume from the 512-step checkpoint up to 1024 (the config's total)
    res2 = train(cfg, tmp_path / "resumed", resume=ckpt, quiet=True)
    assert res2["timesteps"] >= 1024 and res2["resumed_from"] == str(ckpt)
    # the trained model goes through the harness by path
    pol = make_policies([f"agent:{out / 'model.zip'}"], SHORT)[0]
    a = evaluate([pol], SHORT, episodes=2, seed=11)["policies"]
    b = evaluate([pol], SHORT, episodes=2, seed=11)["policies"]
    assert a == b


@pytest.mark.parametrize("name", pretrained_names())
def test_pretrained_agents_load_and_evaluate_deterministically(name):
    pol = make_policies([name], SHORT)[0]
    a = evaluate([pol], SHORT, episodes=2, seed=5)["policies"][pol.name]
    b = evaluate([pol], SHORT, episodes=2, seed=5)["policies"][pol.name]
    c = evaluate([pol], SHORT, episodes=2, seed=5, vector=False)["policies"][pol.name]
    assert a == b
    # single env = vector env up to float32 batch-size effects in torch's matmul (B=1 vs B=2)
    for k, v in a.items():
        assert (v is None and c[k] is None) or v == pytest.approx(c[k], rel=1e-4, abs=1e-6), k


def test_bad_model_files_give_clear_errors(tmp_path):
    cfg = _cfg(tmp_path, "ppo", steps=256)
    out = tmp_path / "run"
    train(cfg, out, quiet=True)
    # corrupt zip
    (tmp_path / "bad.zip").write_bytes(b"PK\x03\x04 not really a zip")
    shutil.copy(out / "model.json", tmp_path / "bad.json")
    with pytest.raises(ValueError, match="cannot load"):
        load_agent(str(tmp_path / "bad.zip"))
    # metadata that does not match the model
    shutil.copy(out / "model.zip", tmp_path / "mism.zip")
    meta = json.loads((out / "model.json").read_text())
    (tmp_path / "mism.json").write_text(json.dumps({**meta, "observation_dim": 10}))
    with pytest.raises(ValueError, match="mismatched"):
        load_agent(str(tmp_path / "mism.zip"))
    # a model whose metadata is missing, a name that is not shipped
    shutil.copy(out / "model.zip", tmp_path / "alone.zip")
    with pytest.raises(ValueError, match="no metadata"):
        load_agent(str(tmp_path / "alone.zip"))
    with pytest.raises(ValueError, match="no model file"):
        load_agent("no-such-agent")
