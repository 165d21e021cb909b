"""SWM-v1: the sensor model (full state included), independent random streams, the latency
rule, the exact clean twin (docs/envs.md, "Versions")."""

import math

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.envs import SWMEnv
from swm_gym.envs.layout import layout

pytestmark = pytest.mark.filterwarnings("ignore:.*is out of date")  # v0 ids, on purpose


def _rollout(env_id="SWM-v1", steps=200, seed=5, actions=None, **kw):
    env = gym.make(env_id, **kw)
    obs, _ = env.reset(seed=seed)
    rows, cur, tilt = [obs], [], []
    for k in range(steps):
        a = np.zeros(env.action_space.shape) if actions is None else actions(k)
        obs, _, te, _, info = env.step(np.asarray(a, dtype=np.float32))
        rows.append(obs)
        cur.append(info["currents"])
        tilt.append(env.unwrapped.true_state().euler[0])  # alpha, beta, gamma
        assert not te
    return np.array(rows), np.array(cur), np.array(tilt)


def test_v1_is_v0_with_the_three_changes():
    v0 = gym.make("SWM-v0").unwrapped.cfg
    v1 = gym.make("SWM-v1").unwrapped.cfg
    assert (v1.sensor_model, v1.rng_streams, v1.latency_rule) == (
        "measured",
        "independent",
        "inclination_only",
    )
    assert (v0.sensor_model, v0.rng_streams, v0.latency_rule) == (
        "orientation_only",
        "shared",
        "whole_command",
    )
    same = {"sensor_model", "rng_streams", "latency_rule"}
    for f in v0.__dataclass_fields__:
        if f not in same:
            assert repr(getattr(v0, f)) == repr(getattr(v1, f)), f


@pytest.mark.parametrize("mode", ["full", "orientation"])
def test_full_state_is_measured_and_noise_changes_it(mode):
    """v1's full-state observation comes from the sensor: its angles differ from the true ones
    by the sensor noise, and a noisier sensor changes it (in v0 only orientation mode did)."""
    lay = layout(mode)
    a_col = lay.index("alpha" if mode == "full" else "alpha_meas")
    obs, _, tilt = _rollout(observation_mode=mode, sensor_noise_deg=0.1, disturbance=None)
    err = np.degrees(obs[1:, a_col] - tilt[:, 0])
    assert 0.07 < err.std() < 0.13  # 0.1 deg of noise (float32 observations)
    priv, _, tilt_p = _rollout(observation_mode=mode, sensor_model="privileged", disturbance=None)
    assert np.abs(priv[1:, a_col] - tilt_p[:, 0].astype(np.float32)).max() <= 1e-7
    quiet, _, _ = _rollout(observation_mode=mode, sensor_noise_deg=0.01, disturbance=None)
    assert not np.array_equal(quiet, obs)
    if mode == "full":  # v0's full state ignores the sensor
        v0a, _, _ = _rollout("SWM-v0", sensor_noise_deg=0.1, disturbance=None)
        v0b, _, _ = _rollout("SWM-v0", sensor_noise_deg=0.01, disturbance=None)
        assert np.array_equal(v0a, v0b)


def test_rates_are_the_filtered_difference_of_the_measured_angles():
    """Without noise or quantization the observed rates are the first-order low-pass of the
    true angles' difference, y_k = y_{k-1} + alpha ((x_k - x_{k-1}) / dt - y_{k-1}),
    started at the true rates (a numpy reference of the compiled sensor)."""
    fc = 150.0
    env = gym.make("SWM-v1", sensor_noise_deg=0.0, rate_filter_hz=fc, disturbance="mixed",
                   disturbance_max=0.3)  # fmt: skip
    u = env.unwrapped
    dt = u.dt
    alpha = 1 - math.exp(-2 * math.pi * fc * dt)
    lay = layout("full")
    cols = [lay.index(n) for n in ("alpha_dot", "beta_dot", "spin_rate")]
    env.reset(seed=3)
    ts = u.true_state()
    y = ts.rates[0].astype(float)
    x_prev = ts.euler[0].astype(float)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(300):
        obs, *_ = env.step(rng.uniform(-0.2, 0.2, 2).astype(np.float32))
        x = u.true_state().euler[0].astype(float)
        d = x - x_prev
        d[2] = (d[2] + math.pi) % (2 * math.pi) - math.pi
        y = y + alpha * (d / dt - y)
        x_prev = x
        worst = max(worst, float(np.max(np.abs(obs[cols] - y) / np.maximum(1.0, np.abs(y)))))
    assert worst < 1e-6  # float32 observations
    with pytest.raises(ValueError, match="rate_filter_hz"):
        gym.make("SWM-v1", rate_filter_hz=600.0)  # above the 500 Hz Nyquist rate at 1 ms


@pytest.mark.parametrize("off", ["disturbance", "randomize"])
def test_switching_a_draw_off_leaves_the_other_streams_bit_identical(off):
    """Independent streams: the start, target and sensor noise of an episode do not depend on
    whether the disturbance or the plant randomization is drawn."""
    base = {"observation_mode": "orientation", "target_max_deg": 3.0, "disturbance": "mixed",
            "disturbance_max": 0.0, "randomize": {"inertia": 0.2}}  # fmt: skip
    other = dict(base, **({"disturbance": None} if off == "disturbance" else {"randomize": None}))
    states = []
    for kw in (base, other):
        env = gym.make("SWM-v1", **kw)
        env.reset(seed=11)
        b = env.unwrapped._task
        states.append((b.target.amp.copy(), b.state.quat.copy(), b.drive.noise_block.copy()))
    for x, y in zip(*states, strict=True):
        assert np.array_equal(x, y)
    # v0's one shared stream: the same switch moves the draws after it
    if off == "randomize":
        v0 = []
        for kw in (base, other):
            env = gym.make("SWM-v0", **kw)
            env.reset(seed=11)
            v0.append(env.unwrapped._task.drive.noise_block.copy())
        assert not np.array_equal(*v0)


@pytest.mark.parametrize("mode", ["full", "orientation"])
def test_clean_twin_is_exact_when_the_disturbance_is_zero(mode):
    """The harness's clean twin (disturbance off) of a scenario whose disturbance bound is 0
    is the same episode: the disturbance-attributable error is exactly 0 (v0 redrew the
    orientation mode's noise: 0.06 deg)."""
    from swm_gym.experiments.harness import evaluate
    from swm_gym.experiments.policies import make_policies
    from swm_gym.experiments.scenarios import Scenario

    pols = "pd" if mode == "full" else "pd-tuned-observer"
    sc = Scenario(name="zero", env_id="SWM-v1", episode_steps=300, steady_window_s=0.1,
                  env_kwargs={"disturbance": "mixed", "disturbance_max": 0.0,
                              "observation_mode": mode})  # fmt: skip
    res = evaluate(make_policies(pols, sc), sc, 3, seed=20, clean=True)
    (m,) = res["policies"].values()
    assert [ep["disturbance_rms_error_deg"] for ep in m["episodes"]] == [0.0, 0.0, 0.0]
    assert m["clean_rms_error_deg"] == m["rms_error_deg"]


@pytest.mark.parametrize("delay", [0.5, 0.999, 2.0, 2.5])
def test_the_spin_currents_are_never_delayed(delay):
    """v1: with no inclination command the currents and the motion are those of no delay,
    for the integer and the fractional part alike; v0's fractional part shifted them."""
    kw = {"disturbance": None, "init_tilt_deg": 0.0}
    ref_obs, ref_cur, _ = _rollout(actuation_delay=0.0, **kw)
    obs, cur, _ = _rollout(actuation_delay=delay, **kw)
    assert np.array_equal(cur, ref_cur)
    assert np.array_equal(obs, ref_obs)
    if delay % 1:
        _, _, v0_tilt_ref = _rollout("SWM-v0", actuation_delay=0.0, **kw)
        _, _, v0_tilt = _rollout("SWM-v0", actuation_delay=delay, **kw)
        assert not np.array_equal(v0_tilt, v0_tilt_ref)


@pytest.mark.parametrize("delay", [0.5, 1.0, 1.5])
def test_the_inclination_command_is_delayed(delay):
    """A torque pulse at tick 10: with the delay d its effect on the tilt begins d periods
    later (the fractional part inside the period), by integer and fractional part."""
    kw = {"disturbance": None, "init_tilt_deg": 0.0, "sensor_model": "privileged"}

    def pulse(k):
        return [0.3, -0.2] if k == 10 else [0.0, 0.0]

    _, _, base = _rollout(actuation_delay=0.0, actions=lambda k: [0, 0], **kw)
    _, _, now = _rollout(actuation_delay=0.0, actions=pulse, **kw)
    _, _, late = _rollout(actuation_delay=delay, actions=pulse, **kw)
    first = int(np.flatnonzero(np.any(now != base, axis=1))[0])
    first_late = int(np.flatnonzero(np.any(late != base, axis=1))[0])
    assert first == 10  # the step that applies the pulse
    assert first_late == 10 + math.floor(delay)
    if delay % 1:  # a fraction of the period with the pulse: less motion than a whole one
        moved = np.abs(late[first_late] - base[first_late]).max()
        assert 0 < moved < np.abs(now[first] - base[first]).max()


@pytest.mark.parametrize("sensor", ["measured", "privileged"])
def test_v1_state_round_trip_continues_identically(sensor):
    # the privileged sensor's state too (its noise SD is 0: set_state refused it once)
    env = gym.make("SWM-v1", observation_mode="full", sensor_model=sensor)
    env.reset(seed=4)
    for _ in range(30):
        env.step(np.full(2, 0.1, np.float32))
    u: SWMEnv = env.unwrapped  # type: ignore[assignment]
    arrays, values = u._task.get_state()
    assert isinstance(values["rngs"][0], list) and len(values["rngs"][0]) == 5
    want = [env.step(np.full(2, -0.1, np.float32))[0] for _ in range(300)]
    u._task.set_state(arrays, values)
    got = [env.step(np.full(2, -0.1, np.float32))[0] for _ in range(300)]
    assert np.array_equal(np.array(want), np.array(got))
    bad = dict(values, rngs=[values["rngs"][0][:3]])
    with pytest.raises(ValueError, match="list of 5 states"):
        u._task.set_state(arrays, bad)


def test_a_suite_refuses_the_privileged_sensor(tmp_path):
    from swm_gym.experiments.suite import load_suite

    f = tmp_path / "s.yaml"
    f.write_text("name: s\nscenarios:\n  - {name: a, env_kwargs: {sensor_model: privileged}}\n")
    with pytest.raises(ValueError, match="privileged"):
        load_suite(str(f))


def test_a_noise_scenario_changes_every_full_state_policy_on_v1():
    """On v0 the noise scenarios left every full-state result bit-identical (the state was
    exact); on v1 the sensor noise reaches every full-state policy."""
    from swm_gym.control.registry import CONTROLLERS
    from swm_gym.experiments.harness import evaluate
    from swm_gym.experiments.policies import make_policies
    from swm_gym.experiments.scenarios import Scenario

    names = [n for n, s in CONTROLLERS.items()
             if s.env_overrides.get("observation_mode") == "full"
             and s.env_overrides.get("action_mode") != "voltage"]  # fmt: skip
    assert len(names) >= 8
    out = {}
    for env_id in ("SWM-v0", "SWM-v1"):
        for noise in (0.01, 0.1):
            kw = {"disturbance": "mixed", "sensor_noise_deg": noise}
            sc = Scenario(
                name="n", env_id=env_id, episode_steps=120, steady_window_s=0.05, env_kwargs=kw
            )
            res = evaluate(make_policies(names, sc), sc, 2, seed=7)
            out[env_id, noise] = {n: m["episodes"] for n, m in res["policies"].items()}
    for n in names:
        assert out["SWM-v0", 0.01][n] == out["SWM-v0", 0.1][n], n  # v0: untouched
        assert out["SWM-v1", 0.01][n] != out["SWM-v1", 0.1][n], n  # v1: every one moves
