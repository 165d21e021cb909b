"""SWM-v0 / SWMTrack-v0: API contracts, reproducibility, vector env, disturbances, bad input."""

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import swm_gym
import swm_gym.physics.params
from swm_gym.envs import SWMEnv, SWMVectorEnv, nominal_params
from swm_gym.envs.layout import TERMINATION_NAMES, layout

IDS = ["SWM-v0", "SWMTrack-v0", "SWM-v1", "SWMTrack-v1"]
MODES = [(a, o) for a in ("torque", "current") for o in ("full", "orientation")]
INFO_KEYS = {
    "tilt_error_deg",
    "spin_rate",
    "sync_lag",
    "reward_tracking",
    "reward_effort",
    "action_clipped",
    "currents",
    "saturated_fraction",
    "privileged_external_torque",
    "termination",
    "spin_rate_cmd",
    "inclination_current_a",
    "coil_temperature_rise_k",
}


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(("action_mode", "obs_mode"), MODES)
@pytest.mark.parametrize("render_mode", [None, "rgb_array", "human"])
def test_gymnasium_check_env(env_id, action_mode, obs_mode, render_mode, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # pygame's window, headless
    env = gym.make(
        env_id, action_mode=action_mode, observation_mode=obs_mode, render_mode=render_mode
    )
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    # documented: matplotlib's Agg backend cannot show the human window
    others = [x for x in w if "non-interactive" not in str(x.message)]
    assert others == [], [str(x.message) for x in others]
    env.close()


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(("action_mode", "obs_mode"), MODES)
def test_sb3_check_env(env_id, action_mode, obs_mode):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id, action_mode=action_mode, observation_mode=obs_mode)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        sb3_checker.check_env(env)
    assert [str(x.message) for x in w] == []


def test_spaces_and_info_keys():
    env = gym.make("SWM-v0")
    assert env.action_space.shape == (2,) and env.action_space.dtype == np.float32
    assert env.observation_space.shape == (13,) and np.all(np.isfinite(env.observation_space.high))
    assert gym.make("SWM-v0", action_mode="current").action_space.shape == (5,)
    assert gym.make("SWM-v0", observation_mode="orientation").observation_space.shape == (10,)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert set(info) == INFO_KEYS
    assert info["currents"].shape == (10,)
    assert env.spec.max_episode_steps == 2000


def _rollout(env, seed, steps, actions_seed=0):
    rng = np.random.default_rng(actions_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out.append(np.concatenate([obs, [r, info["privileged_external_torque"][0]]]))
        if te or tr:
            obs, _ = env.reset()
            out.append(obs)
    return np.concatenate([np.ravel(o) for o in out])


def test_same_seed_same_rollout_and_reset_continuation():
    a = _rollout(gym.make("SWM-v0"), 11, 300)
    b = _rollout(gym.make("SWM-v0"), 11, 300)
    assert np.array_equal(a, b)
    c = _rollout(gym.make("SWM-v0"), 12, 300)
    assert not np.array_equal(a, c)

    def seeded_then_unseeded():
        env = gym.make("SWM-v0")
        env.reset(seed=5)
        first = [env.step(np.zeros(2))[0] for _ in range(20)]
        obs, _ = env.reset()
        return np.concatenate([*first, obs, *[env.step(np.zeros(2))[0] for _ in range(20)]])

    assert np.array_equal(seeded_then_unseeded(), seeded_then_unseeded())


_SCRIPT = """
import hashlib, numpy as np, gymnasium as gym, swm_gym
env = gym.make("SWM-v0", observation_mode="orientation", disturbance="ou")
obs, _ = env.reset(seed=2024)
h = hashlib.sha256(obs.tobytes())
rng = np.random.default_rng(1)
for _ in range(400):
    obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 2))
    h.update(obs.tobytes()); h.update(np.float64(r).tobytes())
print(h.hexdigest())
"""


def test_same_seed_identical_in_separate_processes():
    runs = [
        subprocess.run(
            [sys.executable, "-c", _SCRIPT], capture_output=True, text=True, check=True
        ).stdout.strip()
        for _ in range(2)
    ]
    assert runs[0] == runs[1] and len(runs[0]) == 64


@pytest.mark.parametrize(
    ("env_id", "mode"), [("SWM-v0", "orientation"), ("SWM-v1", "orientation"), ("SWM-v1", "full")]
)
def test_vector_slice_equals_single_env(env_id, mode):
    N, steps = 8, 400
    kw = {"disturbance": "mixed", "observation_mode": mode}
    # short episodes so that every env is truncated and autoreset twice
    venv = gym.make_vec(env_id, num_envs=N, max_episode_steps=150, **kw)
    assert isinstance(venv.unwrapped, SWMVectorEnv)
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1.2, 1.2, (steps, N, 2))
    vobs = [venv.reset(seed=100)[0]]
    vrew, vdone = [], []
    for k in range(steps):
        o, r, te, tr, _ = venv.step(actions[k])
        vobs.append(o)
        vrew.append(r)
        vdone.append(te | tr)
    vobs, vrew, vdone = np.array(vobs), np.array(vrew), np.array(vdone)
    assert vdone.sum(axis=0).min() >= 2
    for i in range(N):
        env = gym.make(env_id, max_episode_steps=150, **kw)  # one timeline rule: 2000
        obs, _ = env.reset(seed=100 + i)
        assert np.abs(obs - vobs[0, i]).max() <= 1e-12
        pending = False
        for k in range(steps):
            if pending:  # NEXT_STEP autoreset: this step returns the reset observation
                obs, _ = env.reset()
                r, pending = 0.0, False
            else:
                obs, r, te, tr, _ = env.step(actions[k, i])
                pending = te or tr
                assert pending == vdone[k, i]
            assert np.abs(obs - vobs[k + 1, i]).max() <= 1e-12, (i, k)
            assert abs(r - vrew[k, i]) <= 1e-12


def test_vector_env_truncates_and_sb3_style_use():
    venv = SWMVectorEnv(num_envs=3, max_episode_steps=50)
    venv.reset(seed=0)
    for _ in range(50):
        _, _, te, tr, _ = venv.step(np.zeros((3, 2)))
    assert tr.all() and not te.any()
    _obs, r, te, tr, _ = venv.step(np.zeros((3, 2)))  # autoreset step
    assert np.all(r == 0) and not tr.any()


def test_pickle_round_trip_continues_identically():
    env = gym.make("SWM-v0")
    env.reset(seed=3)
    for _ in range(100):
        env.step(np.full(2, 0.1))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(400):  # crosses a disturbance / noise block refill
        a = env.step(np.full(2, -0.2))
        b = clone.step(np.full(2, -0.2))
        assert np.array_equal(a[0], b[0]) and a[1] == b[1]
        for key, v in a[4].items():  # the info too (its views are rebound on unpickling)
            assert np.array_equal(v, b[4][key]), key


def test_async_vector_env_works():
    venv = gym.make_vec("SWM-v0", num_envs=2, vectorization_mode="async")
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (2, 13)
    for _ in range(5):
        obs, _r, _te, _tr, _ = venv.step(np.zeros((2, 2), dtype=np.float32))
    assert np.all(np.isfinite(obs))
    venv.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_zero_action_spins_at_commanded_rate_inside_workspace(env_id):
    """Open-loop stable spin: zero action, default disturbances, full episodes."""
    venv = gym.make_vec(env_id, num_envs=16)
    venv.reset(seed=0)
    lag, tilt = [], []
    for _ in range(2000):
        _, _, te, tr, info = venv.step(np.zeros((16, 2)))
        assert not te.any(), info["termination"]
        lag.append(info["sync_lag"])
        tilt.append(np.abs(venv.unwrapped.true_state().euler[:, :2]).max(axis=1))
    assert tr.all()
    lag = np.array(lag)
    # mean spin over the episode = commanded + (lag_end - lag_start)/T: within 1 %
    cmd = 187.5 * np.pi / 30
    rate = cmd + (lag[-1] - lag[0]) / 2.0
    assert np.all(np.abs(rate / cmd - 1) < 0.01)
    assert np.max(np.abs(lag)) < np.radians(10)  # in step all the time
    assert np.degrees(np.max(tilt)) < 1.0  # 0.05 N m moves it by at most ~0.25 deg


def test_bad_input_is_rejected_or_clipped():
    env = gym.make("SWM-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    _, _, _, _, info = env.step(np.array([3.0, -0.5]))
    assert info["action_clipped"] == 1
    with pytest.raises(TypeError, match="unknown keyword"):
        gym.make("SWM-v0", dist="step")
    with pytest.raises(ValueError, match="^action_mode:"):
        gym.make("SWM-v0", action_mode="voltage")
    with pytest.raises(ValueError, match="^spin_level:"):
        gym.make("SWM-v0", spin_level=9)
    with pytest.raises(ValueError, match="^switch_interval:"):
        gym.make("SWM-v0", switch_interval=2.5e-3)
    with pytest.raises(ValueError, match="^randomize:"):
        gym.make("SWM-v0", randomize={"mass": 0.1})
    with pytest.raises(ValueError, match="^disturbance:"):
        gym.make("SWM-v0", disturbance="wind")
    venv = SWMVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros(2))


def test_disturbances_bounded_seeded_and_overridable():
    for kind in ["step", "multistep", "sinusoid", "ou", "impulse"]:
        env = gym.make("SWM-v0", disturbance=kind, disturbance_max=0.03)
        _, info0 = env.reset(seed=4)
        assert info0["disturbance_kind"] == kind
        T = np.array([env.step(np.zeros(2))[4]["privileged_external_torque"] for _ in range(2000)])
        assert np.max(np.linalg.norm(T, axis=1)) <= 0.03 + 1e-12
        assert np.max(np.abs(T[:, 2])) == 0.0  # XY axis by default
        assert np.max(np.linalg.norm(T, axis=1)) > 0.0, kind
        if kind == "step":
            on = np.flatnonzero(np.linalg.norm(T, axis=1) > 0)[0]
            assert 0.1 * 2000 - 1 <= on <= 0.5 * 2000 + 1
            assert np.allclose(T[on:], T[on])
    env = gym.make("SWM-v0", disturbance=None)
    env.reset(seed=0)
    assert not env.step(np.zeros(2))[4]["privileged_external_torque"].any()
    env.unwrapped.set_external_torque(np.array([0.05, 0.0, 0.0]))
    assert np.array_equal(env.step(np.zeros(2))[4]["privileged_external_torque"], [0.05, 0.0, 0.0])
    env.unwrapped.set_external_torque(None)
    assert not env.step(np.zeros(2))[4]["privileged_external_torque"].any()
    with pytest.raises(ValueError, match="external torque"):
        env.unwrapped.set_external_torque(np.array([np.inf, 0, 0]))


def test_domain_randomization_keeps_nominal_params_public():
    env = gym.make("SWM-v0", randomize={})
    nominal = nominal_params(env)
    assert nominal == swm_gym.physics.params.default()
    plants = []
    for s in range(3):
        env.reset(seed=s)
        plants.append(env.unwrapped._task.true_plant(0))
    assert len({p["friction"] for p in plants}) == 3
    assert all(abs(p["curve_scale"] - 1) <= 0.1 for p in plants)
    env.reset(seed=1)
    assert env.unwrapped._task.true_plant(0) == plants[1]
    assert nominal_params(env) == nominal  # unchanged by the draws


def test_termination_reasons():
    env = gym.make("SWM-v0", disturbance=None)
    env.reset(seed=0)
    env.unwrapped.set_external_torque(np.array([10.0, 0.0, 0.0]))  # beyond the magnets
    for _ in range(500):
        _, r, te, _, info = env.step(np.zeros(2))
        if te:
            break
    assert te and TERMINATION_NAMES[info["termination"]] in ("left_workspace", "lost_sync")
    assert r == -1.0 and isinstance(info["termination"], int)
    env.reset(seed=0)
    env.unwrapped._task.state.omega[:] = np.nan
    _, r, te, _, info = env.step(np.zeros(2))
    assert te and TERMINATION_NAMES[info["termination"]] == "non_finite"


def test_render_rgb_array_and_none():
    env = gym.make("SWM-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(2))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (400, 720, 3)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5
    # the frame shows the state: the tilt trace grows and the rotor turns between frames
    assert len(env.unwrapped._trace) == 11
    for _ in range(40):
        env.step(np.array([0.8, -0.8]))
    assert not np.array_equal(frame, env.render())
    env2 = gym.make("SWM-v0")
    env2.reset(seed=0)
    env2.step(np.zeros(2))
    assert env2.render() is None
    assert isinstance(env2.unwrapped, SWMEnv) and len(env2.unwrapped._trace) == 1  # not kept


def test_sb3_adapter_and_a_short_ppo_run(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from swm_gym.envs.sb3 import SWMSB3VecEnv

    venv = SWMSB3VecEnv(num_envs=4, max_episode_steps=64)
    venv.seed(5)
    obs = venv.reset()
    single = gym.make("SWM-v0", max_episode_steps=64)  # the same timeline rule (horizon 2000)
    assert np.array_equal(obs[2], single.reset(seed=7)[0])
    for k in range(64):
        obs, r, dones, infos = venv.step(np.zeros((4, 2)))
        o1, r1, _te, _tr, i1 = single.step(np.zeros(2))
        if k < 63:
            assert np.array_equal(obs[2], o1) and np.isclose(r[2], r1)
        # the adapter's per-env infos carry the single env's keys and values
        assert set(i1) <= set(infos[2]), set(i1) - set(infos[2])
        for key, v in i1.items():
            assert np.allclose(infos[2][key], v, rtol=1e-6), key
    assert dones.all() and infos[2]["TimeLimit.truncated"]
    assert np.array_equal(infos[2]["terminal_observation"], o1)
    model = PPO(
        "MlpPolicy",
        VecMonitor(SWMSB3VecEnv(num_envs=4, max_episode_steps=128)),
        n_steps=64,
        batch_size=64,
        n_epochs=1,
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=512)
    model.save(tmp_path / "ppo")
    act, _ = PPO.load(tmp_path / "ppo", device="cpu").predict(obs, deterministic=True)
    assert act.shape == (4, 2) and np.all(np.isfinite(act))


def test_make_without_import_and_control_period_kwarg():
    code = (
        "import gymnasium as gym; env = gym.make('swm_gym:SWM-v0'); "
        "print(env.reset(seed=0)[0].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(13,)"
    env = gym.make("SWM-v0", control_period=2e-3)
    assert nominal_params(env).timing.control_period == 2e-3
    env.reset(seed=0)
    env.step(np.zeros(2))
    assert env.unwrapped._task.dt == 2e-3
    with pytest.raises(ValueError, match="^control_period:"):
        gym.make("SWM-v0", control_period=3e-4)


def test_fixed_target_kwarg():
    env = gym.make("SWM-v0", target_deg=(5.0, -2.0))
    obs, _ = env.reset(seed=0)
    lay = layout("full")
    target = obs[[lay.index("alpha_target"), lay.index("beta_target")]]
    assert np.allclose(np.degrees(target), [5.0, -2.0], atol=1e-5)
    with pytest.raises(ValueError, match="^target_deg:"):
        gym.make("SWM-v0", target_deg=(25.0, 0.0))
    with pytest.raises(ValueError, match="^target_deg:"):
        gym.make("SWMTrack-v0", target_deg=(5.0, 0.0))


def test_vector_reset_mask_resets_only_the_masked_envs():
    """Gymnasium's options["reset_mask"]: the masked envs start new episodes (as a full reset
    with the same seeds would start them), the others go on untouched; the reset info has
    the single env's keys, per env, with Gymnasium's "_key" masks."""
    import gymnasium as gym

    n = 6
    a = gym.make_vec("SWM-v0", num_envs=n, max_episode_steps=50)
    twin = gym.make_vec("SWM-v0", num_envs=n, max_episode_steps=50)
    fresh = gym.make_vec("SWM-v0", num_envs=n, max_episode_steps=50)
    obs, info = a.reset(seed=10)
    twin.reset(seed=10)
    assert set(info) == {"disturbance_kind", "spin_rate_cmd"} and info["spin_rate_cmd"].shape == (
        n,
    )
    single = gym.make("SWM-v0")
    _, s_info = single.reset(seed=12)
    assert info["disturbance_kind"][2] == s_info["disturbance_kind"]
    rng = np.random.default_rng(0)
    for _ in range(5):
        act = rng.uniform(-1, 1, (n, 2))
        last, *_ = a.step(act)
        twin.step(act)
    mask = np.array([False, True, False, False, True, False])
    obs, info = a.reset(seed=[None, 101, None, None, 104, None], options={"reset_mask": mask})
    ref, _ = fresh.reset(seed=[100, 101, 102, 103, 104, 105])
    assert np.array_equal(obs[mask], ref[mask]) and np.array_equal(obs[~mask], last[~mask])
    assert np.array_equal(info["_spin_rate_cmd"], mask)
    # the envs not reset go on exactly as their twins; the reset ones as fresh episodes
    for _ in range(5):
        act = rng.uniform(-1, 1, (n, 2))
        o, *_ = a.step(act)
        t, *_ = twin.step(act)
        f, *_ = fresh.step(act)
        assert np.array_equal(o[~mask], t[~mask]) and np.array_equal(o[mask], f[mask])
    for bad, err in [
        ([True] * n, TypeError),
        (np.ones(n + 1, bool), ValueError),
        (np.ones(n, int), TypeError),
        (np.zeros(n, bool), ValueError),
    ]:
        with pytest.raises(err, match="reset_mask"):
            a.reset(options={"reset_mask": bad})


def test_variant_ids_are_the_standard_suites_scenarios():
    """SWM-<scenario>-v0 ("." as "p") for every scenario of the standard suite: the
    scenario's env options (over its base id's) and its episode length; reachable by
    `swm_gym:ID` in a fresh interpreter (Gymnasium imports the module), as RL Zoo's
    --gym-packages does."""
    import subprocess
    import sys

    import swm_gym
    from swm_gym.experiments.scenarios import env_kwargs
    from swm_gym.experiments.suite import load_suite

    _, scs0 = load_suite("standard_v0")
    _, scs1 = load_suite("standard")
    scs1 = [sc for sc in scs1 if sc.env_id.endswith("-v1")]  # SWMPhysical-v1: issue 32
    assert swm_gym.VARIANT_IDS == tuple(swm_gym.variant_id(sc.name) for sc in scs0) + tuple(
        swm_gym.variant_id(sc.name, 1) for sc in scs1
    )
    assert swm_gym.variant_id("amp_0.5") == "SWM-amp_0p5-v0"
    assert {sc.env_id for sc in scs0} == {"SWM-v0", "SWMPhysical-v0"}
    for version, sc in [(0, sc) for sc in scs0] + [(1, sc) for sc in scs1]:
        v = gym.make(swm_gym.variant_id(sc.name, version))
        ref = gym.make(sc.env_id, **env_kwargs(sc))
        assert v.spec.max_episode_steps == sc.episode_steps
        assert repr(v.unwrapped.cfg) == repr(ref.unwrapped.cfg), sc.name
    code = "import gymnasium as gym; e = gym.make('swm_gym:SWM-amp_0p5-v0'); print(e.spec.id)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       cwd="/")  # fmt: skip
    assert r.stdout.strip() == "SWM-amp_0p5-v0"


def test_render_fps_is_the_control_rate_and_frames_are_labelled():
    """One frame per step at render_fps = 1 / dt: a recorded video plays in real time; the
    frame carries its labels (header, legend) where Pillow is installed."""
    for period, fps in ((None, 1000), (0.00025, 4000)):
        kw = {} if period is None else {"control_period": period}
        env = gym.make("SWM-v0", render_mode="rgb_array", **kw)
        assert env.unwrapped.dt == pytest.approx(1.0 / fps)
        assert env.metadata["render_fps"] == fps and type(env.unwrapped).metadata is not None
    env = gym.make("SWM-v0", render_mode="rgb_array")
    env.reset(seed=1)
    for _ in range(50):
        env.step(np.zeros(2))
    frame = env.render()
    pytest.importorskip("PIL")
    header = frame[:30, :400]
    assert (header < 100).any(), "no header text"  # dark text on white


@pytest.mark.slow  # writes a video (moviepy: the video extra)
def test_record_video_plays_in_real_time(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo
    from moviepy import VideoFileClip

    env = RecordVideo(gym.make("SWM-v0", render_mode="rgb_array", max_episode_steps=150),
                      str(tmp_path), episode_trigger=lambda e: True)  # fmt: skip
    env.reset(seed=0)
    done = False
    while not done:
        *_, te, tr, _ = env.step(np.zeros(2))
        done = te or tr
    env.close()
    (video,) = tmp_path.glob("*.mp4")
    clip = VideoFileClip(str(video))
    assert clip.duration == pytest.approx(0.15, abs=0.002)  # 150 steps of 1 ms
    clip.close()


def test_human_mode_runs_at_real_time_and_refreshes_at_most_at_its_rate(monkeypatch):
    """The human window: the sim never runs ahead of the wall clock (a lower bound, whatever
    the machine's load) and the window shows at most HUMAN_FPS frames per second of sim."""
    import time

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    env = gym.make("SWM-v0", render_mode="human")
    env.reset(seed=0)
    t0 = time.perf_counter()
    n = 200
    for _ in range(n):
        env.step(np.zeros(2))
    wall = time.perf_counter() - t0
    sim = n * env.unwrapped.dt
    assert wall >= 0.95 * sim
    shown = env.unwrapped.shown_frames
    assert 1 <= shown <= sim * env.unwrapped.HUMAN_FPS + 2
    env.close()


def _tilt_push(**kw):
    """The tilt [rad] that one 0.1 ms period of an inclination torque adds to the free motion
    (short against the magnetic oscillation: the motion is still ballistic, T t^2 / 2 I)."""
    out = []
    for a in (0.0, 0.2):
        env = gym.make(
            "SWM-v1", disturbance=None, sensor_model="privileged", control_period=1e-4, **kw
        )
        env.reset(seed=3)
        obs = env.step(np.array([a, 0.0]))[0]
        out.append(obs[layout("full").index("alpha")])
    return out[1] - out[0]


def test_plant_scale_is_a_fixed_plant_error_the_nominal_model_does_not_see():
    base = _tilt_push()
    assert base > 0  # a positive T_X tilts alpha up
    # the torque's response is inversely the inertia and proportional to the curve
    assert _tilt_push(plant_scale={"inertia": 0.5}) / base == pytest.approx(2.0, rel=0.05)
    assert _tilt_push(plant_scale={"curve_scale": 1.5}) / base == pytest.approx(1.5, rel=0.05)
    env = gym.make("SWM-v1", plant_scale={"inertia": 0.5, "curve_scale": 1.5, "friction": 2.0})
    env.reset(seed=0)
    assert nominal_params(env) == nominal_params(gym.make("SWM-v1"))
    true = env.unwrapped._task.true_plant(0)
    assert true["curve_scale"] == 1.5
    assert np.allclose(true["inertia"], 0.5 * nominal_params(env).rotor.inertia)
    # composed with the randomization: the draws are around the scaled plant, and the state's
    # range check accepts them
    env = gym.make("SWM-v1", plant_scale={"curve_scale": 1.5}, randomize={"curve_scale": 0.2})
    for s in range(4):
        env.reset(seed=s)
        assert 1.5 * 0.8 <= env.unwrapped._task.true_plant(0)["curve_scale"] <= 1.5 * 1.2
        env.unwrapped._task.set_state(*env.unwrapped._task.get_state())
    with pytest.raises(ValueError, match=r"plant_scale\.curve_scale"):
        gym.make("SWM-v1", plant_scale={"curve_scale": -1.0})
    with pytest.raises(ValueError, match="unknown key"):
        gym.make("SWM-v1", plant_scale={"mass": 2.0})
