"""RL baselines: config validation, a tiny end-to-end training run with resume, the shipped
agents (deterministic evaluation), bad model files."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_metrics_close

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

WALL = {"time/fps", "time/time_elapsed", "eval/wall_s", "wall_s"}  # wall-clock columns
# on v0, where the shipped agents were trained (their metadata's env_id)
SHORT = Scenario(name="short", env_id="SWM-v0", env_kwargs={"disturbance": "mixed"},
                 episode_steps=150, steady_window_s=0.05)  # fmt: skip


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


def _weights(path):
    import torch

    return torch.load(path, weights_only=True)


@pytest.mark.slow  # end-to-end (make test-fast skips it; CI runs it)
def test_tiny_training_run_checkpoints_and_exact_resume(tmp_path):
    cfg = _cfg(tmp_path, "orientation", stack=2, steps=1024)
    out = tmp_path / "run"
    res = train(cfg, out, quiet=True)
    assert res["timesteps"] >= 1024 and 0 < res["env_share"] < 1
    for f in ("model.pt", "model.json", "model.zip", "progress.csv", "evaluations.csv"):
        assert (out / f).exists(), f
    rows = (out / "evaluations.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,") and len(rows) >= 3
    meta = json.loads((out / "model.json").read_text())
    assert meta["kind"] == "orientation" and meta["observation_dim"] == 20
    ckpt = out / "checkpoints" / "model_512.pt"
    assert (
        ckpt.exists() and ckpt.with_suffix(".json").exists() and ckpt.with_suffix(".npz").exists()
    )
    straight = _weights(out / "model.pt")
    progress = (out / "progress.csv").read_text().splitlines()
    evals = (out / "evaluations.csv").read_text().splitlines()
    # resume from the 512-step checkpoint into the same folder, up to 1024
    res2 = train(cfg, out, resume=ckpt, quiet=True)
    assert res2["timesteps"] == res["timesteps"] and res2["resumed_from"] == str(ckpt)
    resumed = _weights(out / "model.pt")
    assert straight.keys() == resumed.keys()
    for k in straight:  # the same weights as the uninterrupted run: the resume is exact
        assert torch_equal(straight[k], resumed[k]), k

    # the logs were cut back to the checkpoint's rows and continued as before: the same rows
    # but for the wall-clock columns, and the rows replaced are kept beside them
    def cells(lines):
        head = lines[0].split(",")
        keep = [i for i, k in enumerate(head) if k not in WALL]
        return [[r.split(",")[i] for i in keep] for r in lines]

    progress2 = (out / "progress.csv").read_text().splitlines()
    assert cells(progress2) == cells(progress)
    evals2 = (out / "evaluations.csv").read_text().splitlines()
    assert cells(evals2) == cells(evals)
    assert (out / "progress.superseded_512.csv").is_file()
    # resuming a finished run says so and touches no log
    size = (out / "progress.csv").stat().st_size
    done = out / "checkpoints" / "model_done"
    (tmp_path / "short").mkdir()
    cfg_short = _cfg(tmp_path / "short", "orientation", stack=2, steps=512)
    with pytest.raises(ValueError, match="nothing to train"):
        train(cfg_short, out, resume=ckpt, quiet=True)
    assert (out / "progress.csv").stat().st_size == size and not done.exists()
    # the trained model goes through the harness by path (safe format)
    pol = make_policies([f"agent:{out / 'model.pt'}"], SHORT)[0]
    a = evaluate([pol], SHORT, episodes=2, seed=11)["policies"]
    b = evaluate([pol], SHORT, episodes=2, seed=11)["policies"]
    assert a == b


def torch_equal(x, y) -> bool:
    import torch

    return bool(torch.equal(x, y))


def _in_float64(pol):
    """The policy's deterministic action computed in float64 (the mean of its Gaussian, clipped
    to the box as SB3's predict does): float32 matmul results depend on the batch size, and a
    high-gain closed loop carries that difference on (ppo-v1-generalist: 1.2e-4 of its steady
    offset between 1 and 2 envs in float32, 1e-14 in float64)."""
    import torch

    net = pol.model.double()
    low, high = net.action_space.low, net.action_space.high

    def predict(x, deterministic=True, **_):
        with torch.no_grad():
            obs = torch.as_tensor(np.asarray(x, dtype=np.float64))
            act = net.action_net(net.mlp_extractor.forward_actor(obs)).numpy()
        return np.clip(act, low, high), None

    pol.model = type("Float64Policy", (), {"predict": staticmethod(predict)})()
    return pol


@pytest.mark.parametrize("name", pretrained_names())
def test_pretrained_agents_load_and_evaluate_deterministically(name):
    pol = make_policies([name], SHORT)[0]
    a = evaluate([pol], SHORT, episodes=2, seed=5)["policies"][pol.name]
    b = evaluate([pol], SHORT, episodes=2, seed=5)["policies"][pol.name]
    assert a == b
    # single env = vector env: the same preprocessing, features and harness per env. In
    # float64 the batch size no longer changes the policy's arithmetic, so they agree to
    # rounding (tighter than the float32 path's 1e-4 could be held to)
    pol = _in_float64(pol)
    v = evaluate([pol], SHORT, episodes=2, seed=5)["policies"][pol.name]
    c = evaluate([pol], SHORT, episodes=2, seed=5, vector=False)["policies"][pol.name]
    assert_metrics_close(v, c, rel=1e-8, abs_=1e-12)


class _Payload:
    """Unpickling this creates a marker file: what a crafted model file could do."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


@pytest.mark.slow  # trains a tiny agent
def test_bad_and_crafted_model_files_give_clear_errors_and_run_nothing(tmp_path):
    import base64
    import pickle
    import zipfile

    import torch

    cfg = _cfg(tmp_path, "ppo", steps=256)
    out = tmp_path / "run"
    train(cfg, out, quiet=True)
    meta = json.loads((out / "model.json").read_text())
    # corrupt weights
    (tmp_path / "bad.pt").write_bytes(b"not a torch file")
    shutil.copy(out / "model.json", tmp_path / "bad.json")
    with pytest.raises(ValueError, match="cannot load|does not fit"):
        load_agent(str(tmp_path / "bad.pt"))
    # metadata that does not match the weights
    shutil.copy(out / "model.pt", tmp_path / "mism.pt")
    spec = dict(meta["policy"], net_arch=[8])
    (tmp_path / "mism.json").write_text(json.dumps({**meta, "policy": spec}))
    with pytest.raises(ValueError, match="cannot load|does not fit"):
        load_agent(str(tmp_path / "mism.pt"))
    # weights whose metadata is missing, a name that is not shipped
    shutil.copy(out / "model.pt", tmp_path / "alone.pt")
    with pytest.raises(ValueError, match="no metadata"):
        load_agent(str(tmp_path / "alone.pt"))
    with pytest.raises(ValueError, match="no model file"):
        load_agent("no-such-agent")
    # crafted files: a .pt that unpickles code, an SB3 zip with a code payload
    marker = tmp_path / "pwned"
    torch.save({"x": _Payload(str(marker))}, tmp_path / "evil.pt")
    shutil.copy(out / "model.json", tmp_path / "evil.json")
    with pytest.raises(ValueError, match="cannot load|does not fit"):
        load_agent(str(tmp_path / "evil.pt"))
    evil_zip = tmp_path / "evil.zip"
    with zipfile.ZipFile(out / "model.zip") as src, zipfile.ZipFile(evil_zip, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "data":
                d = json.loads(data)
                blob = base64.b64encode(pickle.dumps(_Payload(str(marker)))).decode()
                d["policy_class"] = {":type:": "x", ":serialized:": blob}
                data = json.dumps(d).encode()
            dst.writestr(item, data)
    shutil.copy(out / "model.json", tmp_path / "evil.json")
    with pytest.raises(ValueError, match="trust-pickle"):
        load_agent(str(evil_zip))
    with pytest.raises(ValueError, match="trust-pickle"):
        make_policies([f"sb3:{evil_zip}"], SHORT)
    with pytest.raises(ValueError, match="trust-pickle"):
        make_policies([f"agent:{evil_zip}"], SHORT)
    with pytest.raises(ValueError, match="trust-pickle"):
        train(cfg, tmp_path / "again", resume=evil_zip, quiet=True)
    assert not marker.exists()
    # the payload is real: loading the zip when trusted runs it (then fails on the junk class)
    with pytest.raises(ValueError):
        load_agent(str(evil_zip), trust_pickle=True)
    assert marker.exists()
    # and the opt-in does load a genuine zip
    pol = make_policies([f"sb3:{out / 'model.zip'}"], SHORT, trust_pickle=True)[0]
    assert pol.act(np.zeros((1, 13), np.float32), ())[0].shape == (1, 2)


@pytest.mark.slow  # a subprocess training run
def test_sigint_saves_a_checkpoint_that_resumes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    cfg = _cfg(tmp_path, "ppo", steps=10_000_000)
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "swm_gym.cli", "train", "--config", str(cfg), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # SIGINT as Ctrl-C delivers it, also where the suite runs as a background job (whose
        # children start with SIGINT ignored)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    progress = out / "progress.csv"
    t0 = time.time()
    while time.time() - t0 < 120 and not (
        progress.exists() and len(progress.read_text().splitlines()) >= 3
    ):
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout + stderr
    ckpts = sorted(out.glob("checkpoints/model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    assert ckpts, stderr
    n = int(ckpts[-1].stem.split("_")[1])
    rows = len(progress.read_text().splitlines())
    (tmp_path / "more").mkdir()
    more = _cfg(tmp_path / "more", "ppo", steps=n + 512)
    res = train(more, out, resume=ckpts[-1], quiet=True)
    assert res["timesteps"] >= n + 512
    assert len(progress.read_text().splitlines()) > rows  # appended


@pytest.mark.slow  # a tiny RL Zoo run in a subprocess
def test_rl_zoo_trains_on_swm_with_the_shipped_hyperparameters(tmp_path):
    """`python -m rl_zoo3.train --algo ppo --env ID --gym-packages swm_gym` with
    configs/rl_zoo/ppo.yml (a tiny budget); the file has a block for every env id."""
    import subprocess
    import sys

    import yaml

    pytest.importorskip("rl_zoo3")
    import swm_gym
    from swm_gym.experiments.harness import make_policies

    conf = Path(__file__).resolve().parents[1] / "configs" / "rl_zoo" / "ppo.yml"
    assert set(yaml.safe_load(conf.read_text())) == {*swm_gym.ENV_IDS, *swm_gym.VARIANT_IDS}
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "SWM-amp_0p5-v0",
           "--gym-packages", "swm_gym", "--conf-file", str(conf), "-n", "512",
           "--eval-freq", "-1", "-f", str(tmp_path), "--seed", "1",
           "--hyperparams", "n_envs:2", "n_steps:128", "batch_size:128", "n_epochs:1"]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    (zip_,) = (tmp_path / "ppo").glob("SWM-amp_0p5-v0_1/SWM-amp_0p5-v0.zip")
    (pol,) = make_policies([f"sb3:{zip_}"], SHORT, trust_pickle=True)
    a, _ = pol.act(np.zeros((1, 13), np.float32), pol.init_state(1))
    assert a.shape == (1, 2)


def test_training_on_swmtrack(tmp_path):
    """swm-gym train takes SWMTrack-v0: the adapter runs the id's registered options (the
    moving target), and the periodic evaluation runs on that task too."""
    from swm_baselines.train import make_env

    cfg = tmp_path / "track.yaml"
    cfg.write_text(TINY.format(agent="ppo", stack=1, steps=256).replace("SWM-v0:", "SWMTrack-v0:")
                   .replace("eval_scenario: clean_step_to_5deg", "eval_scenario: random_torques")
                   .replace("eval_freq: 512", "eval_freq: 256"))  # fmt: skip
    env_id, c = load_config(cfg)
    venv, chains = make_env(env_id, c, 2, 0)
    assert chains[0].base.venv.cfg.target_mode == "moving"
    venv.close()
    res = train(cfg, tmp_path / "run", quiet=True)
    meta = json.loads((tmp_path / "run" / "model.json").read_text())
    assert res["timesteps"] >= 256 and meta["env_id"] == "SWMTrack-v0"


RECURRENT = """
SWM-v0:
  agent: orientation
  algorithm: recurrent_ppo
  policy: MlpLstmPolicy
  n_envs: 4
  n_timesteps: {steps}
  n_steps: 64
  batch_size: 128
  n_epochs: 2
  policy_kwargs: {{net_arch: [16], lstm_hidden_size: 8}}
  eval_freq: 256
  eval_episodes: 2
  eval_scenario: clean_step_to_5deg
  checkpoint_freq: 256
  tensorboard: false
  seed: 3
"""


def test_recurrent_config_is_checked(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text(RECURRENT.format(steps=512).replace("policy: MlpLstmPolicy", "policy: MlpPolicy"))
    with pytest.raises(
        ValueError, match=r"policy must be one of \['MlpLstmPolicy'\] with algorithm recurrent_ppo"
    ):
        load_config(p)
    p.write_text(TINY.format(agent="ppo", stack=1, steps=512).replace(
        "net_arch: [32, 32]", "net_arch: [32], lstm_hidden_size: 8"))  # fmt: skip
    with pytest.raises(ValueError, match="need algorithm: recurrent_ppo"):
        load_config(p)
    p.write_text(RECURRENT.format(steps=512).replace("lstm_hidden_size: 8", "n_lstm_layers: 0"))
    with pytest.raises(ValueError, match="n_lstm_layers must be a positive integer"):
        load_config(p)


@pytest.mark.slow  # end-to-end
def test_recurrent_ppo_trains_resumes_exactly_and_acts_as_trained(tmp_path):
    """RecurrentPPO (sb3-contrib): the safe format rebuilds its LSTM policy; the harness's
    agent carries the LSTM state through an episode, as the model's own predict does; a
    resume restores the rollout's LSTM state, so the weights equal an uninterrupted run's."""
    from sb3_contrib import RecurrentPPO

    cfg = tmp_path / "r.yaml"
    cfg.write_text(RECURRENT.format(steps=512))
    out = tmp_path / "run"
    train(cfg, out, quiet=True)
    meta = json.loads((out / "model.json").read_text())
    assert meta["algorithm"] == "recurrent_ppo"
    assert meta["policy"]["class"] == "RecurrentActorCriticPolicy"
    assert meta["policy"]["lstm"]["lstm_hidden_size"] == 8
    straight = _weights(out / "model.pt")
    ckpt = out / "checkpoints" / "model_256.pt"
    train(cfg, out, resume=ckpt, quiet=True)
    resumed = _weights(out / "model.pt")
    for k in straight:
        assert torch_equal(straight[k], resumed[k]), k
    # the shipped-format agent acts as the SB3 model does, step by step with its LSTM state
    pol = load_agent(str(out / "model.pt"), SHORT)
    ref = RecurrentPPO.load(str(out / "model.zip"), device="cpu")
    rng = np.random.default_rng(0)
    state, lstm = pol.init_state(3), None
    for k in range(5):
        obs = rng.normal(0, 0.05, (3, 10))
        a, state = pol.act(obs, state)
        x = obs.astype(np.float32)  # frame_stack 1, no scaling
        b, lstm = ref.predict(x, state=lstm, episode_start=np.full(3, k == 0), deterministic=True)
        assert np.allclose(a, np.clip(b, -1, 1), atol=1e-6), k
    # the harness runs it batched and one episode at a time alike
    a = evaluate([pol], SHORT, episodes=2, seed=5)["policies"][pol.name]
    c = evaluate([pol], SHORT, episodes=2, seed=5, vector=False)["policies"][pol.name]
    assert_metrics_close(a, c, rel=1e-4, abs_=1e-6)
