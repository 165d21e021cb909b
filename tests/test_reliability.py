"""Reliability (issue 10): no silent bad states, bounded settings, checked shapes, one
disturbance timeline, validated configs; fuzzing over actions, env options and presets.
Each test here failed on 0.1.0 (the model-file and training items are in test_baselines.py)."""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import subprocess
import sys
from contextlib import contextmanager

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import swm_gym  # noqa: F401
from swm_gym.envs import SWMEnv
from swm_gym.envs.disturbances import KINDS, DisturbanceParams, draw_disturbance
from swm_gym.envs.disturbances import evaluate_disturbance as ev_dist
from swm_gym.envs.layout import TERMINATION_NAMES, layout
from swm_gym.experiments.scenarios import Scenario, load_scenario
from swm_gym.physics.loader import from_dict
from swm_gym.physics.params import RotorParams, default, paper


@contextmanager
def deadline(seconds: int):
    """Fail (instead of hanging) if the block takes longer than ``seconds``."""

    def boom(signum, frame):
        raise TimeoutError(f"took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# -- 2. reset hands back a working rotor, or says why it cannot ---------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"params": paper()}, "preset 'paper'.*tumbles"),
        ({"spin_level": 5}, "no direction"),
        ({"spin_level": 3, "switch_interval": 1e-3}, "out of step"),
    ],
)
def test_failing_spin_up_is_an_error_naming_the_setting(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("SWM-v0", **kwargs)


@pytest.mark.slow
def test_every_level_the_spin_map_holds_starts():
    """No false alarms: every case of docs/spin_map.json that holds (default preset) gives a
    working env whose reset is in step at zero tilt."""
    cases = json.loads(open("docs/spin_map.json").read())["cases"]
    held = [c for c in cases if c["held"] and c["level"] < 5]
    assert len(held) >= 10
    for c in held:
        env = gym.make(
            "SWM-v0", spin_level=c["level"], switch_interval=c["switch_interval_ms"] * 1e-3
        )
        obs, _ = env.reset(seed=0)
        tilt = obs[[layout("full").index("alpha"), layout("full").index("beta")]]
        assert np.abs(tilt).max() < math.radians(0.5), c
        _, _, te, _, info = env.step(np.zeros(2))
        assert not te, (c, TERMINATION_NAMES[info["termination"]])


# -- 3. never a non-finite observation ---------------------------------------------------------
def test_heavy_friction_integrates_stably():
    """0.1.0 returned all-NaN observations at friction >= 0.45 (RK4 at 0.25 ms is unstable for
    c/I_t = 11650 1/s); the substep now follows the plant's damping (5 substeps here)."""
    p = dataclasses.replace(default(), rotor=RotorParams(friction=0.45))
    env = gym.make("SWM-v0", params=p)
    assert env.unwrapped.cfg.n_sub > default().timing.substeps(0.0)
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    for _ in range(200):
        obs, _, te, _, _ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        if te:  # 8.8 of the 9.8 N m the coils can give go to drag: sync is easily lost
            obs, _ = env.reset()
    # more friction than the coils can overcome at 187.5 rpm: refused at make, with the reason
    p = dataclasses.replace(default(), rotor=RotorParams(friction=0.6))
    with pytest.raises(ValueError, match="out of step"):
        gym.make("SWM-v0", params=p)


def test_absurd_friction_is_refused():
    p = dataclasses.replace(default(), rotor=RotorParams(friction=1e4))
    with pytest.raises(ValueError, match="substeps"):
        gym.make("SWM-v0", params=p)


def test_terminating_step_on_a_non_finite_state_returns_a_finite_observation():
    env = gym.make("SWM-v0")
    env.reset(seed=0)
    env.unwrapped._task.state.omega[:] = np.nan
    obs, r, te, _, info = env.step(np.zeros(2))
    assert te and TERMINATION_NAMES[info["termination"]] == "non_finite" and r == -1.0
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)


# -- 4. absurd settings are errors, fast --------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs",
    [
        {"control_period": 1e-9},
        {"horizon_steps": 10**9},
        {"params": "substep"},
        {"params": "ramp"},
    ],
)
def test_absurd_settings_raise_quickly(kwargs):
    with deadline(20), pytest.raises(ValueError):
        if kwargs.get("params") == "substep":
            gym.make("SWM-v0", params=from_dict({"timing": {"substep": 1e-12}}))
        elif kwargs.get("params") == "ramp":
            gym.make("SWM-v0", params=from_dict({"timing": {"ramp_time": 1e6}}))
        else:
            gym.make("SWM-v0", **kwargs)


# -- 5. the SB3 adapter checks its actions ------------------------------------------------------
def test_sb3_adapter_checks_action_shape_and_finiteness():
    pytest.importorskip("stable_baselines3")
    from swm_gym.envs.sb3 import SWMSB3VecEnv

    venv = SWMSB3VecEnv(num_envs=3, max_episode_steps=50)
    venv.reset()
    for bad in (np.zeros((3, 5)), np.zeros((2, 2)), np.zeros(6), np.zeros((3, 2, 1))):
        with pytest.raises(ValueError, match="shape"):
            venv.step(bad)
    with pytest.raises(ValueError, match="non-finite"):
        venv.step(np.full((3, 2), np.nan))
    obs, *_ = venv.step(np.zeros((3, 2)))  # still usable
    assert np.all(np.isfinite(obs))


# -- 6. one disturbance timeline ----------------------------------------------------------------
@pytest.mark.parametrize("episode_steps", [300, 2500])
def test_native_vector_env_equals_sync_vector_env_at_any_episode_length(episode_steps):
    N, steps = 3, 2600 if episode_steps > 2000 else 700
    native = gym.make_vec("SWM-v0", num_envs=N, max_episode_steps=episode_steps)
    sync = gym.vector.SyncVectorEnv(
        [lambda: gym.make("SWM-v0", max_episode_steps=episode_steps) for _ in range(N)],
        autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP,
    )
    o1, _ = native.reset(seed=3)
    o2, _ = sync.reset(seed=3)
    assert np.abs(o1 - o2).max() <= 1e-9
    rng = np.random.default_rng(0)
    for _ in range(steps):
        a = rng.uniform(-0.3, 0.3, (N, 2))
        o1, r1, t1, u1, _ = native.step(a)
        o2, r2, t2, u2, _ = sync.step(a)
        assert np.abs(o1 - o2).max() <= 1e-9 and np.abs(r1 - r2).max() <= 1e-9
        assert np.array_equal(t1, t2) and np.array_equal(u1, u2)


@pytest.mark.parametrize("kind", KINDS)
def test_disturbances_repeat_after_the_horizon_instead_of_freezing(kind):
    horizon = 2.0
    P = DisturbanceParams.zeros(1, horizon)
    draw_disturbance(P, 0, kind, np.random.default_rng(4), horizon, 0.05)
    t = np.linspace(0.0, horizon, 800, endpoint=False)[None]
    first, later = ev_dist(P, np.array([0]), t), ev_dist(P, np.array([0]), t + 3 * horizon)
    if kind == "sinusoid":  # runs on continuously
        assert np.abs(later).max() > 0.0
    else:
        np.testing.assert_allclose(later, first, atol=1e-12)


# -- 8. configs are validated before anything runs ----------------------------------------------
def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "swm_gym.cli", *args], capture_output=True, text=True, cwd=cwd
    )


@pytest.mark.parametrize(
    ("yaml_text", "match"),
    [
        ("env_kwargs: {spinlevel: 2}\n", "unknown option.*spinlevel"),
        ("env_kwargs: {spin_level: '2'}\n", "spin_level"),
        ("env_id: CartPole-v1\n", "not an SWM env"),
        ("env_id: SWM-v9\n", "unknown 'SWM-v9'"),
        ("episode_steps: 100\nsteady_window_s: 1.0\n", "longer than the episode"),
        ("episodes_steps: 100\n", "unknown scenario key"),
    ],
)
def test_bad_scenarios_are_errors_naming_the_key(tmp_path, yaml_text, match):
    sc = tmp_path / "sc.yaml"
    sc.write_text(yaml_text)
    with pytest.raises(ValueError, match=match) as e:
        load_scenario(str(sc))
    assert str(sc) in str(e.value)  # names the file


def test_bad_scenario_through_the_cli_exits_2(tmp_path):
    sc = tmp_path / "sc.yaml"
    sc.write_text("env_kwargs: {spinlevel: 2}\n")
    r = _cli("evaluate", "--policies", "pid", "--scenario", str(sc), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert (
        "unknown option(s) ['spinlevel']" in r.stderr
        and not (tmp_path / "o" / "results.json").exists()
    )


def test_unwritable_out_and_unknown_policy_fail_before_running(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    r = _cli("evaluate", "--policies", "pid", "--scenario", "paper_fig9", "--out", str(f))
    assert r.returncode == 2 and "is a file" in r.stderr
    r = _cli(
        "evaluate", "--policies", "pidd", "--scenario", "paper_fig9", "--out", str(tmp_path / "o")
    )
    assert r.returncode == 2 and "unknown policy 'pidd'" in r.stderr
    r = _cli("reproduce", "--fast", "--out", str(f))
    assert r.returncode == 2 and "is a file" in r.stderr


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ("learning_rate_schedule: linera", "learning_rate_schedule must be one of"),
        ("gamma: 2.0", r"gamma must be in \(0, 1\]"),
        ("env_kwargs: {spinlevel: 2}", "unknown option"),
        ("policy: CnnPolicy", "policy must be one of"),
        ("eval_scenario: nope", "eval_scenario must be one of"),
        ("policy_kwargs: {activation_fn: gelu}", "activation_fn must be one of"),
    ],
)
def test_bad_training_configs_are_errors(tmp_path, line, match):
    pytest.importorskip("stable_baselines3")
    from swm_baselines.train import load_config

    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"SWM-v0:\n  agent: ppo\n  {line}\n")
    with pytest.raises(ValueError, match=match):
        load_config(cfg)


def test_bad_training_config_through_the_cli_exits_2(tmp_path):
    pytest.importorskip("stable_baselines3")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("SWM-v0:\n  agent: ppo\n  gamma: 2.0\n")
    r = _cli("train", "--config", str(cfg), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "gamma must be in (0, 1]" in r.stderr and not (tmp_path / "o").exists()


def test_scenario_values_are_checked():
    with pytest.raises(ValueError, match="steady_window_s"):
        Scenario(name="x", steady_window_s=float("nan"))
    with pytest.raises(ValueError, match="unknown option"):
        Scenario(name="x", env_kwargs={"tilt": 1})


# -- fuzzing: every input is a clear error or a finite, in-space observation ------------------
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
_actions = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=0, max_size=6),
    st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=2),
)


@pytest.fixture(scope="module")
def fuzz_env():
    env = gym.make("SWM-v0")
    env.reset(seed=0)
    return env


@FUZZ
@given(actions=st.lists(_actions, min_size=1, max_size=8))
def test_fuzz_actions(fuzz_env, actions):
    env = fuzz_env
    env.reset(seed=1)
    for a in actions:
        arr = np.asarray(a, dtype=np.float64)
        if arr.shape != (2,) or not np.all(np.isfinite(arr)):
            with pytest.raises(ValueError):
                env.step(arr)
            continue
        obs, r, te, _tr, info = env.step(arr)
        assert env.observation_space.contains(obs) and np.all(np.isfinite(obs))
        assert math.isfinite(r) and 0 <= info["action_clipped"] <= 2
        if te:
            env.reset(seed=2)


_kwargs = st.fixed_dictionaries(
    {},
    optional={
        # mostly valid values, so that many draws build an env and run it
        "spin_level": st.one_of(
            st.integers(1, 2), st.integers(1, 2), st.integers(-2, 7), st.floats(0, 5), st.just("1")
        ),
        "switch_interval": st.sampled_from([8e-3, 8e-3, 16e-3, 2e-3, 3.3e-3, -1.0, 0.0, 1e9]),
        "target_max_deg": st.one_of(st.floats(-10, 40), st.just(float("nan"))),
        "disturbance": st.sampled_from([None, "mixed", "step", "ou", "zigzag", 3]),
        "disturbance_max": st.one_of(
            st.floats(-1, 2), st.sampled_from([float("nan"), float("inf")])
        ),
        "sensor_noise_deg": st.one_of(st.floats(-1, 5), st.just(float("nan"))),
        "horizon_steps": st.one_of(st.integers(-5, 3000), st.just(10**8)),
        "control_period": st.sampled_from([None, None, None, 1e-9, 2.5e-4, 5e-4, 1e-3, 3e-4, 2.0]),
        "randomize": st.one_of(
            st.booleans(),
            st.none(),
            st.dictionaries(st.sampled_from(["inertia", "friction", "bogus"]), st.floats(-1, 2)),
        ),
        "workspace_deg": st.one_of(st.floats(-5, 100), st.just(float("nan"))),
        "observation_mode": st.sampled_from(["full", "orientation", "both"]),
        "action_mode": st.sampled_from(["torque", "current", "voltage"]),
    },
)


@FUZZ
@given(kwargs=_kwargs)
def test_fuzz_env_options(kwargs):
    with deadline(60):
        try:
            env = gym.make("SWM-v0", **kwargs)
        except (ValueError, TypeError) as e:
            assert str(e)  # a message that says what is wrong
            return
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs), kwargs
        for _ in range(20):
            obs, _r, te, _tr, _ = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs) and np.all(np.isfinite(obs)), kwargs
            if te:
                break


_preset = st.fixed_dictionaries(
    {},
    optional={
        "rotor": st.fixed_dictionaries(
            {},
            optional={
                "friction": st.one_of(st.floats(-1, 5), st.just(float("nan"))),
                "I_a": st.one_of(st.floats(-1e-4, 1e-3), st.just(float("nan"))),
                "I_t": st.floats(1e-6, 1e-3),
            },
        ),
        "coils": st.fixed_dictionaries(
            {}, optional={"u_sat": st.floats(-1, 3), "u_spin": st.floats(-1, 3)}
        ),
        "timing": st.fixed_dictionaries(
            {},
            optional={
                "substep": st.sampled_from([2.5e-4, 1e-4, 1e-12, 3e-4, 0.0]),
                "ramp_time": st.one_of(st.floats(-1, 5), st.just(float("nan"))),
            },
        ),
        "curve": st.one_of(
            st.just({"kind": "calibrated"}),
            st.fixed_dictionaries({"kind": st.just("shipped"), "name": st.just("iron_core")}),
            st.fixed_dictionaries({"kind": st.just("calibrated"), "scale": st.floats(0, 3)}),
        ),
    },
)


@FUZZ
@given(preset=_preset)
def test_fuzz_preset_values(preset):
    with deadline(60):
        try:
            params = from_dict(preset)
            env = gym.make("SWM-v0", params=params)
        except ValueError as e:
            assert str(e)
            return
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        for _ in range(20):
            obs, *_ = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs) and np.all(np.isfinite(obs)), preset


def test_single_env_is_an_swmenv():
    assert isinstance(gym.make("SWM-v0").unwrapped, SWMEnv)


def test_a_negative_zero_target_bound_resets():
    """hypothesis found target_max_deg=-0.0 (it passes ">= 0"): uniform(0, -0) refused it."""
    import gymnasium as gym

    env = gym.make("SWM-v1", target_max_deg=-0.0)
    obs, _ = env.reset(seed=0)
    assert np.isfinite(obs).all()
