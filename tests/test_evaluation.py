"""The evaluation harness: schema, determinism, single env == vector env, bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

from swm_gym.experiments.harness import Scenario, SpinOnly, evaluate, load_scenario, write_results

KEYS = {
    "rms_error_deg",
    "max_ss_error_deg",
    "ss_offset_deg",
    "settling_time_s",
    "rms_current_a",
    "saturation_fraction",
    "failure_rate",
}


def test_scenarios_load_and_reject_unknown_keys(tmp_path):
    sc = load_scenario("paper_fig9")
    assert sc.external_torque == (0.05, 0.0, 0.0) and sc.env_kwargs["target_deg"] == [5.0, 0.0]
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nepisode_step: 10\n")
    with pytest.raises(ValueError, match="unknown scenario key"):
        load_scenario(str(bad))
    with pytest.raises(ValueError, match="not found"):
        load_scenario("no_such_scenario")
    with pytest.raises(ValueError, match="external_torque"):
        Scenario(name="x", external_torque=(1.0, 2.0))


def test_schema_determinism_and_single_equals_vector(tmp_path):
    sc = Scenario(
        name="short", env_kwargs={"disturbance": "mixed"}, episode_steps=300, steady_window_s=0.1
    )
    a = evaluate([SpinOnly()], sc, episodes=3, seed=5)
    b = evaluate([SpinOnly()], sc, episodes=3, seed=5)
    c = evaluate([SpinOnly()], sc, episodes=3, seed=5, vector=False)
    assert a["policies"] == b["policies"]
    for k in KEYS:
        va, vc = a["policies"]["spin-only"][k], c["policies"]["spin-only"][k]
        assert (va is None and vc is None) or va == pytest.approx(vc, rel=1e-12, abs=1e-12), k
    files = write_results(a, tmp_path)
    data = json.loads((tmp_path / "results.json").read_text())
    assert set(data) >= {"scenario", "episodes", "seed", "policies"}
    assert KEYS <= set(data["policies"]["spin-only"])
    assert (tmp_path / "results.md").read_text().count("| spin-only |") == 1
    assert all(f.exists() for f in files)


def test_metrics_measure_what_they_say():
    """Spin-only under the paper's torque: the rotor stays near zero tilt, so the error to a
    5 deg target is ~5 deg, never settles, no failure; currents all at +-1 A."""
    sc = load_scenario("paper_fig9")
    m = evaluate([SpinOnly()], sc, episodes=2, seed=0)["policies"]["spin-only"]
    assert 4.5 < m["max_ss_error_deg"] < 5.5 and m["settling_time_s"] is None
    assert m["failure_rate"] == 0.0 and m["rms_current_a"] == pytest.approx(1.0)
    assert abs(m["spin_rate_error"]) < 0.01 * 187.5 * np.pi / 30


def test_failures_are_counted():
    class Push:
        name = "push"

        def init_state(self, num_envs):
            return ()

        def act(self, obs, state):
            return np.ones((obs.shape[0], 2)), state

    sc = Scenario(
        name="push",
        env_kwargs={"disturbance": None},
        external_torque=(8.0, 0, 0),
        episode_steps=400,
        steady_window_s=0.1,
    )
    assert evaluate([Push()], sc, episodes=2, seed=0)["policies"]["push"]["failure_rate"] == 1.0


@pytest.mark.slow  # end-to-end (make test-fast skips it; CI runs it)
def test_cli_evaluate_and_bad_policy(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "swm_gym.cli",
            "evaluate",
            "--policies",
            "spin-only,ol,pd-observer",
            "--scenario",
            "clean_step_to_5deg",
            "--episodes",
            "2",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["episodes"] == 2 and list(res["policies"]) == ["spin-only", "ol", "pd-observer"]
    assert "| pd-observer |" in out.stdout
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "swm_gym.cli",
            "evaluate",
            "--policies",
            "xyz",
            "--scenario",
            "paper_fig9",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "unknown policy" in bad.stderr


@pytest.mark.slow  # end-to-end (make test-fast skips it; CI runs it)
def test_sb3_model_through_the_harness_and_a_corrupt_file(tmp_path):
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    model = PPO(
        "MlpPolicy", gym.make("SWM-v0"), n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu"
    )
    model.learn(total_timesteps=64)
    model.save(tmp_path / "tiny")
    args = [
        sys.executable,
        "-m",
        "swm_gym.cli",
        "evaluate",
        "--scenario",
        "paper_fig9",
        "--episodes",
        "2",
        "--out",
        str(tmp_path / "ev"),
    ]
    refused = subprocess.run(
        [*args, "--policies", f"spin-only,sb3:{tmp_path / 'tiny.zip'}"],
        capture_output=True,
        text=True,
    )
    assert refused.returncode == 2 and "--trust-pickle" in refused.stderr, refused.stderr
    args.append("--trust-pickle")
    ok = subprocess.run(
        [*args, "--policies", f"spin-only,sb3:{tmp_path / 'tiny.zip'}"],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    res = json.loads((tmp_path / "ev" / "results.json").read_text())
    assert set(res["policies"]) == {"spin-only", "tiny"}
    (tmp_path / "bad.zip").write_bytes(b"not a zip file")
    bad = subprocess.run(
        [*args, "--policies", f"sb3:{tmp_path / 'bad.zip'}"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "cannot load SB3 model" in bad.stderr


@pytest.mark.slow  # four tiny SB3 models
def test_sb3_prefix_loads_any_sb3_algorithm(tmp_path):
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import A2C, SAC, TD3

    from swm_gym.experiments.harness import Scenario, make_policies
    from swm_gym.experiments.policies import sb3_algorithm

    env = gym.make("SWM-v0", max_episode_steps=20)

    def small():  # a fresh dict each: SB3 adds its own keys to it
        return {"net_arch": [8]}

    models = {
        "SAC": SAC("MlpPolicy", env, learning_starts=5, buffer_size=50, batch_size=8,
                   policy_kwargs=small(), seed=0, device="cpu"),
        "TD3": TD3("MlpPolicy", env, learning_starts=5, buffer_size=50, batch_size=8,
                   policy_kwargs=small(), seed=0, device="cpu"),
        "A2C": A2C("MlpPolicy", env, n_steps=8, policy_kwargs=small(), seed=0, device="cpu"),
    }  # fmt: skip
    sc = Scenario(name="s", env_kwargs={}, episode_steps=10, steady_window_s=0.005)
    obs = np.zeros((1, 13), np.float32)
    for algo, m in models.items():
        m.learn(total_timesteps=16)
        m.save(tmp_path / algo)
        path = tmp_path / f"{algo}.zip"
        assert sb3_algorithm(str(path)) == algo  # read from the zip's JSON, nothing unpickled
        for spec in (f"sb3:{path}", f"sb3:{algo.lower()}:{path}"):
            (pol,) = make_policies([spec], sc, trust_pickle=True)
            a, _ = pol.act(obs, pol.init_state(1))
            assert a.shape == (1, 2) and np.allclose(a, m.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="unknown algorithm 'XYZ'"):
        make_policies([f"sb3:XYZ:{tmp_path / 'SAC.zip'}"], sc, trust_pickle=True)
    with pytest.raises(ValueError, match="as PPO"):  # the wrong algorithm named: a clear error
        make_policies([f"sb3:PPO:{tmp_path / 'SAC.zip'}"], sc, trust_pickle=True)


def test_make_policies_names_and_errors(tmp_path):
    from swm_gym.experiments.harness import make_policies, policy_names

    sc = load_scenario("paper_fig9")
    pols = make_policies("ol, pid-observer", sc)
    assert [p.name for p in pols] == ["ol", "pid-observer"]
    assert pols[1].env_overrides["observation_mode"] == "orientation"
    assert {"ol", "ol-fourier", "pd", "pd-observer", "pid"} <= set(policy_names())
    with pytest.raises(ValueError, match="duplicate"):
        make_policies("ol,ol", sc)
    with pytest.raises(ValueError, match="at least one"):
        make_policies(" , ", sc)
    with pytest.raises(ValueError, match="no such file"):
        make_policies(f"sb3:{tmp_path / 'missing.zip'}", sc, trust_pickle=True)
