"""The fast paths of issue 14 against their references: the default fidelity's rollouts are
bit-identical to the ones recorded before the optimisation (scripts/record_rollouts.py), and
every fast path equals the path it replaces."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "rollouts_v0_2.npz"
RECORDER = ROOT / "scripts" / "record_rollouts.py"


def test_default_fidelity_rollouts_are_bit_identical_to_the_recorded_ones(tmp_path):
    """Recorded before the fast paths (commit 44cf074's kernel) and now, in a fresh interpreter
    that loads the kernels from numba's cache, as the recording did: numba's freshly JIT-compiled
    code and the code it loads from its cache can differ in the last bit (measured: the warm
    start's quaternion by 1 ulp with the fast-math flags "arcp"/"nsz", docs/benchmarks.md), so
    the comparison runs the recorder twice and compares the second (cached) run."""
    out = tmp_path / "now.npz"
    for _ in range(2):  # the first run writes the cache if it is stale
        subprocess.run([sys.executable, str(RECORDER), "--out", str(out)], check=True, cwd=ROOT)
    ref, now = np.load(DATA), np.load(out)
    assert set(now.files) == set(ref.files)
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
