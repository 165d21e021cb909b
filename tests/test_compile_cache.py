"""Results do not depend on how or when the code was compiled: one rollout of every
controller (and of the env alone) in a fresh process with an empty numba cache, which
compiles everything in-process, and again in a fresh process that loads that cache, are
bit-identical (physics.binding, "Floating point"). Slow: the cold process compiles the env
and every controller kernel (~2-4 min on the 2-core CI machine)."""

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow

ROLLOUTS = r"""
import hashlib, warnings
warnings.simplefilter("ignore")
import gymnasium as gym, numpy as np
import swm_gym
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import CONTROLLERS, make_controller

def env_for(name):
    spec = CONTROLLERS[name]
    volt = spec.env_overrides.get("action_mode") == "voltage"
    env_id = "SWMPhysical-v0" if volt else "SWM-v1"
    return gym.make_vec(env_id, num_envs=3, disturbance="mixed", disturbance_max=0.3,
                        **spec.env_overrides)

def digest(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:20]

venv = gym.make_vec("SWM-v1", num_envs=3, disturbance="mixed", disturbance_max=0.3)
venv.reset(seed=[1, 2, 3])
rng = np.random.default_rng(0)
rows = []
for _ in range(150):
    venv.step(rng.uniform(-0.3, 0.3, (3, 2)))
    ts = venv.unwrapped.true_state()
    rows.append(np.concatenate([ts.euler.ravel(), ts.rates.ravel()]))
print("env", digest(np.array(rows)))
for name in CONTROLLERS:
    venv = env_for(name)
    ctl = make_controller(name, context_from_env(venv))
    obs, _ = venv.reset(seed=[7, 8, 9])
    state = ctl.init_state(3)
    acts, rows = [], []
    for _ in range(150):
        a, state = ctl.act(obs, state)
        obs, *_ = venv.step(a)
        ts = venv.unwrapped.true_state()
        acts.append(a)
        rows.append(np.concatenate([ts.euler.ravel(), ts.rates.ravel()]))
    print(name, digest(np.array(acts), np.array(rows)))
"""


def _run(cache_dir):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    r = subprocess.run([sys.executable, "-c", ROLLOUTS], capture_output=True, text=True,
                       env=env, timeout=1500, check=False)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout.splitlines()


def test_cold_and_warm_compile_cache_give_the_same_bits(tmp_path):
    cache = tmp_path / "numba_cache"
    cache.mkdir()
    cold = _run(cache)  # compiles everything in-process (and fills the cache)
    assert any(cache.rglob("*.nbi")), "the cold run wrote no cache"
    warm = _run(cache)  # loads every kernel from the cache
    assert len(cold) > 10 and cold[0].startswith("env ")
    assert cold == warm, [(c, w) for c, w in zip(cold, warm, strict=True) if c != w]
