"""The fast paths of issue 14 against their references: the default fidelity's rollouts are
bit-identical to the ones recorded before the optimisation (scripts/record_rollouts.py), and
every fast path equals the path it replaces."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "rollouts_v0_2.npz"
RECORDER = ROOT / "scripts" / "record_rollouts.py"


def test_default_fidelity_rollouts_are_bit_identical_to_the_recorded_ones(tmp_path):
    """Recorded before the fast paths (commit 44cf074's kernel) and now, in a fresh interpreter
    that loads the kernels from numba's cache, as the recording did: numba's freshly JIT-compiled
    code and the code it loads from its cache can differ in the last bit (measured: the warm
    start's quaternion by 1 ulp with the fast-math flags "arcp"/"nsz", CHANGELOG.md), so
    the comparison runs the recorder twice and compares the second (cached) run."""
    out = tmp_path / "now.npz"
    for _ in range(2):  # the first run writes the cache if it is stale
        subprocess.run([sys.executable, str(RECORDER), "--out", str(out)], check=True, cwd=ROOT)
    ref, now = np.load(DATA), np.load(out)
    # info keys declared after the recording: the coils' temperature rise, 0 on every recorded
    # config (none has the thermal model); nothing else may be new or missing
    new = set(now.files) - set(ref.files)
    assert set(ref.files) <= set(now.files)
    assert new and all("info.coil_temperature_rise_k" in k for k in new), sorted(new)
    for k in new:
        if not k.endswith("#sha256"):
            assert not np.any(now[k]), k
    same_cpu = str(ref["meta/cpu"]) == str(now["meta/cpu"])
    for key in sorted(ref.files):
        if key.endswith("#sha256"):
            if same_cpu:
                assert str(now[key]) == str(ref[key]), f"{key}: not bit-identical"
        elif key != "meta/cpu":
            # on another CPU numba's code may contract differently (FMA): last-bit differences
            # grow over 200 steps to ~1e-8 in the observations
            np.testing.assert_allclose(now[key], ref[key], rtol=0, atol=0 if same_cpu else 1e-5)


def _ou_loop(rng, n, bound, axes):
    # the OU knots as drawn before issue 14 (one size-3 draw per knot)
    import math

    from swm_gym.envs.disturbances import OU_DT, OU_TAU

    a = math.exp(-OU_DT / OU_TAU)
    sd = bound / 3.0
    x = rng.normal(0.0, sd, 3)
    if axes == "xy":
        x[2] = 0.0
    out = np.zeros((n, 3))
    for k in range(n):
        out[k] = x
        x = a * x + math.sqrt(1 - a * a) * sd * rng.normal(size=3)
        if axes == "xy":
            x[2] = 0.0
    return out


def test_ou_knots_equal_the_per_knot_loop_bit_for_bit():
    from swm_gym.envs.disturbances import DisturbanceParams, draw_disturbance

    for axes in ("xy", "xyz"):
        for seed in range(5):
            P = DisturbanceParams.zeros(2, 2.0)
            draw_disturbance(P, 1, "ou", np.random.default_rng(seed), 2.0, 0.05, axes)
            ref = _ou_loop(np.random.default_rng(seed), P.ou.shape[1], 0.05, axes)
            assert np.array_equal(P.ou[1], ref)
            assert not P.ou[0].any()
            # and the generator is left where the loop leaves it (later draws unchanged)
            r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
            draw_disturbance(P, 0, "ou", r1, 2.0, 0.05, axes)
            _ou_loop(r2, P.ou.shape[1], 0.05, axes)
            assert r1.random() == r2.random()


def test_compiled_disturbance_blocks_equal_the_numpy_reference_bit_for_bit():
    """evaluate_disturbance_into (the envs' path) against evaluate_disturbance (numpy, kept as
    the reference): every kind, several rows at once, finite and infinite periods, times
    across the period's wrap (an exact multiple included)."""
    import math

    from swm_gym.envs.disturbances import (
        KINDS,
        DisturbanceParams,
        draw_disturbance,
        evaluate_disturbance,
        evaluate_disturbance_into,
    )

    kinds = [*KINDS, "mixed", None]
    for seed in range(120):
        rng = np.random.default_rng(seed)
        B = int(rng.integers(1, 7))
        horizon = float(rng.choice([0.5, 2.0, 5.0]))
        P = DisturbanceParams.zeros(B, horizon)
        if seed % 4 == 0:
            P.period = math.inf
        for i in range(B):
            kind = kinds[(seed + i) % len(kinds)]
            draw_disturbance(
                P, i, kind, rng, horizon, float(rng.uniform(0.01, 0.2)), "xy" if i % 2 else "xyz"
            )
        idx = np.sort(rng.choice(B, int(rng.integers(1, B + 1)), replace=False))
        k0 = rng.integers(0, 12000, len(idx))
        k0[0] = round(horizon / 1e-3) - 100  # the block crosses t = period exactly
        t = (k0[:, None] + np.arange(256)[None, :]) * 1e-3
        out = np.full((B, 256, 3), np.nan)
        evaluate_disturbance_into(P, idx.astype(np.int64), t, out)
        ref = evaluate_disturbance(P, idx, t)
        assert out[idx].tobytes() == ref.tobytes(), seed
        rest = np.setdiff1d(np.arange(B), idx)
        assert np.isnan(out[rest]).all()  # the other rows untouched


def test_batched_reset_tilt_equals_one_env_at_a_time():
    """The vector env's batched reset quaternions equal single envs' (seed s + i)."""
    import gymnasium as gym

    import swm_gym  # noqa: F401

    venv = gym.make_vec("SWM-v0", num_envs=5)
    venv.reset(seed=40)
    q = venv.unwrapped._task.state.quat.copy()
    for i in range(5):
        env = gym.make("SWM-v0")
        env.reset(seed=40 + i)
        assert np.array_equal(env.unwrapped._task.state.quat[0], q[i])


def test_limit_anchor_is_the_env_step_physics():
    """The bench's limit anchor (an independent transcription) steps a rotor as the env does."""
    import gymnasium as gym

    import swm_gym  # noqa: F401
    from swm_gym.experiments.limit_anchor import LimitAnchor

    env = gym.make("SWM-v0", disturbance=None)
    env.reset(seed=5)
    env.unwrapped.set_external_torque(np.array([0.02, -0.01, 0.0]))
    t = env.unwrapped._task
    anchor = LimitAnchor(env.unwrapped.cfg.params, 1)
    anchor.quat[:] = t.state.quat
    anchor.omega[:] = t.state.omega
    anchor.row[:] = t.state.row0 % len(t.consts.rows)
    a = np.array([[0.3, -0.7]])
    anchor.step(a)
    env.step(a[0])
    np.testing.assert_allclose(anchor.quat, t.state.quat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(anchor.omega, t.state.omega, rtol=0, atol=1e-9)


# -- the opt-in fast fidelity -------------------------------------------------------------------
def test_fast_fidelity_halves_the_substeps_and_stays_within_its_stated_error():
    import gymnasium as gym
    import pytest

    import swm_gym  # noqa: F401

    assert gym.make("SWM-v0", fidelity="fast").unwrapped.cfg.n_sub == 2
    assert gym.make("SWM-v0").unwrapped.cfg.n_sub == 4
    # the coil model's electrical bound is kept: no fewer substeps there
    assert gym.make("SWMPhysical-v0", fidelity="fast").unwrapped.cfg.n_sub == 7
    with pytest.raises(ValueError, match="fidelity"):
        gym.make("SWM-v0", fidelity="fastest")
    runs = {}
    for fid in ("default", "fast"):
        env = gym.make_vec("SWM-v0", num_envs=4, fidelity=fid, disturbance="step")
        env.reset(seed=9)
        tilt = []
        for _ in range(1000):  # 1 s, zero inclination action: the spin law alone
            env.step(np.zeros((4, 2)))
            tilt.append(env.unwrapped._task.state.euler[:, :2].copy())
        runs[fid] = np.array(tilt)
    err = np.abs(runs["fast"] - runs["default"]).max()
    assert 0 < err < 2e-4  # docs/model.md section 8: measured 4e-5 rad with pd-tuned


# -- the threading policy -----------------------------------------------------------------------
def test_threading_policy_settings_and_choice(monkeypatch):
    from types import SimpleNamespace

    import pytest

    from swm_gym.physics import binding as threads

    calls = []
    clock = [0.0]  # the policy's clock, advanced by the builds themselves: no real timing
    monkeypatch.setattr(threads, "time", SimpleNamespace(perf_counter=lambda: clock[0]))

    def slow(*a):
        calls.append("s")
        clock[0] += 2e-3

    def fast(*a):
        calls.append("t")
        clock[0] += 1e-6

    assert threads.ThreadPolicy(slow, fast, 16).mode == "serial"  # below 64: serial
    assert threads.ThreadPolicy(slow, fast, 16).direct() is slow
    assert threads.ThreadPolicy(slow, fast, 4096, 1).mode == "serial"
    p = threads.ThreadPolicy(slow, fast, 4096)
    for _ in range(2 * threads.PROBE_CALLS + 5):
        p()
    assert p.mode == "threaded"  # the faster build wins the probe
    assert calls[: 2 * threads.PROBE_CALLS] == ["s", "t"] * threads.PROBE_CALLS
    assert calls[2 * threads.PROBE_CALLS :] == ["t"] * 5
    q = threads.ThreadPolicy(fast, slow, 4096)  # now the serial one is faster
    for _ in range(2 * threads.PROBE_CALLS + 1):
        q()
    assert q.mode == "serial"
    monkeypatch.setenv(threads.ENV_VAR, "1")
    assert threads.ThreadPolicy(slow, fast, 4096).mode == "serial"
    for bad in ("0", "two", "-3"):
        monkeypatch.setenv(threads.ENV_VAR, bad)
        with pytest.raises(ValueError, match=threads.ENV_VAR):
            threads.ThreadPolicy(slow, fast, 4096)
    with pytest.raises(ValueError, match="num_threads"):
        threads.ThreadPolicy(slow, fast, 64, 10**6)


@pytest.mark.parametrize("env_id", ["SWM-v0", "SWM-v1"])
def test_threaded_and_serial_vector_envs_are_bit_identical(env_id):
    import gymnasium as gym

    import swm_gym  # noqa: F401

    out = []
    for n in (1, 2):
        env = gym.make_vec(env_id, num_envs=70, num_threads=n, max_episode_steps=40)
        obs, _ = env.reset(seed=1)
        acts = np.random.default_rng(2).uniform(-1, 1, (60, 70, 2))
        rec = [obs]
        for a in acts:
            rec.append(env.step(a)[0])
        out.append(np.array(rec))
    assert np.array_equal(out[0], out[1])


def test_serial_and_threaded_builds_refuse_a_non_finite_action_alike():
    """One check for both builds: the step is refused before anything changes, naming the
    first bad env, and the env steps on from where it was."""
    import gymnasium as gym

    import swm_gym  # noqa: F401

    res = []
    for n in (1, 2):
        env = gym.make_vec("SWM-v0", num_envs=70, num_threads=n, max_episode_steps=40)
        env.reset(seed=3)
        a = np.zeros((70, 2))
        env.step(a)
        before = env.unwrapped.get_state() if hasattr(env.unwrapped, "get_state") else None
        bad = a.copy()
        bad[41, 1] = np.inf
        bad[57, 0] = np.nan
        with pytest.raises(ValueError, match="non-finite") as e:
            env.step(bad)
        assert "41" in str(e.value) and "57" not in str(e.value)
        if before is not None:
            after = env.unwrapped.get_state()
            assert all(np.array_equal(before[0][k], after[0][k]) for k in before[0])
        res.append(env.step(a)[0])
    assert np.array_equal(res[0], res[1])


def _threaded_rollout():
    import gymnasium as gym

    import swm_gym  # noqa: F401

    env = gym.make_vec("SWM-v0", num_envs=8, num_threads=2, max_episode_steps=40)
    obs, _ = env.reset(seed=4)
    for a in np.random.default_rng(5).uniform(-1, 1, (20, 8, 2)):
        obs = env.step(a)[0]
    return obs


def test_threaded_step_after_a_fork():
    """The thread pool does not survive a fork (the child has none of the parent's threads:
    a copied pool would wait forever for them); a child forked after threaded steps steps
    threaded again, with the parent's results."""
    import multiprocessing as mp

    parent = _threaded_rollout()  # creates the pool
    with mp.get_context("fork").Pool(1) as pool:
        child = pool.apply_async(_threaded_rollout).get(timeout=60)
    assert np.array_equal(parent, child)


def test_python_hamilton_product_equals_quat_multiply_bit_for_bit():
    from swm_gym.envs.task import _hamilton
    from swm_gym.physics.geometry import quat_multiply

    rng = np.random.default_rng(0)
    for _ in range(2000):
        a, b = rng.normal(size=4), rng.normal(size=4)
        assert np.array_equal(np.array(_hamilton(a.tolist(), b.tolist())), quat_multiply(a, b))


def _leaves(x) -> list:
    if isinstance(x, np.ndarray):
        return [x]
    if isinstance(x, tuple):
        return [y for z in x for y in _leaves(z)]
    return []


def test_the_compiled_step_stays_bound_to_the_batchs_own_arrays():
    """The serial step holds the batch's arrays in a StructRef built once (task_nb.StepArgs)
    and the threaded one a flat tuple: every operation must update those arrays in place.
    Checked by identity (all 60) after resets (with options), steps across block refills,
    autoresets, a reset mask, the external-torque override, set_state and pickling."""
    import pickle

    import gymnasium as gym
    from numba import njit

    import swm_gym  # noqa: F401

    @njit
    def bound(ws):
        return ws.actions, ws.active, ws.consts, ws.state, ws.plant, ws.target, ws.drive, ws.out

    def check(t):
        own = _leaves((t.actions, t.active, t.consts, t.state, t.plant, t.target, t.drive, t.out))
        serial = _leaves(bound(t._kernel.serial.args[0][0]))
        threaded = [a for a in t._kernel.parallel.args if isinstance(a, np.ndarray)]
        assert len(own) == len(serial) == len(threaded) == 60
        for i, (a, b, c) in enumerate(zip(own, serial, threaded, strict=True)):
            assert a is b and a is c, i

    env = gym.make("SWM-v0", disturbance="mixed")
    t = env.unwrapped._task
    env.reset(seed=0, options={"euler_deg": (1.0, -2.0, 0.0)})
    env.unwrapped.set_external_torque(np.array([0.01, 0.0, 0.0]))
    for _ in range(300):  # past a block refill (256 samples)
        env.step(env.action_space.sample())
    env.unwrapped.set_external_torque(None)
    env.reset(seed=1, options={"spin_start_s": 0.01})
    check(t)
    check(pickle.loads(pickle.dumps(env.unwrapped))._task)

    venv = gym.make_vec("SWM-v0", num_envs=3, max_episode_steps=5)
    t = venv._task
    venv.reset(seed=0)
    for _ in range(12):  # autoresets
        venv.step(venv.action_space.sample())
    venv.reset(options={"reset_mask": np.array([True, False, True])})
    arrays, values = venv.get_state()
    venv.step(venv.action_space.sample())
    venv.set_state(arrays, values)
    check(t)
