"""The declared observation / info layout is the one source: the kernel's observation equals
the layout's numpy ``observe``, the spaces, the controllers' unpacking, the agents' scaling and
the docs are derived from it; reset options start the rotor where they say."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.control.context import unpack_obs
from swm_gym.envs import true_state
from swm_gym.envs.layout import (
    INFO_FIELDS,
    OBSERVATION_MODES,
    layout,
    markdown_table,
    observe,
)
from swm_gym.physics import switching

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("mode", list(OBSERVATION_MODES))
def test_kernel_observation_equals_the_layouts_numpy_observe(mode):
    env = gym.make("SWM-v0", observation_mode=mode, randomize=True)
    obs, _ = env.reset(seed=4)
    task = env.unwrapped._task
    rng = np.random.default_rng(0)
    for _k in range(60):
        obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        st = task.state
        j = st.k[0] - st.block_start[0]
        noise = task.drive.noise_block[:1, j] * task.plant.noise_sd[:1, None]
        row = (st.row0[0] + (st.k[0] // task.consts.sps)) % task.sym.n_rows
        field = np.array([switching.row_theta(task.sym, row)])
        ts = true_state(env)
        euler = np.concatenate([ts.euler, ts.rates], axis=1)
        ref = observe(mode, euler, ts.target, noise, field)
        np.testing.assert_allclose(obs, ref[0].astype(np.float32), rtol=1e-6, atol=1e-6)
    assert env.observation_space.shape == (layout(mode).dim,)
    assert np.array_equal(env.observation_space.high, layout(mode).high.astype(np.float32))


def test_unpacking_reads_entries_by_name():
    for mode in OBSERVATION_MODES:
        lay = layout(mode)
        obs = np.arange(lay.dim, dtype=float)[None] * 0.01
        o = unpack_obs(obs, mode)
        prefix = "" if mode == "full" else "_meas"
        assert o.angles[0, 0] == obs[0, lay.index("alpha" + prefix)]
        assert o.target[0, 1] == obs[0, lay.index("beta_target")]
        assert (o.rates is None) == (mode == "orientation")
    with pytest.raises(ValueError, match="no entry"):
        layout("orientation").index("alpha_dot")


def test_docs_tables_are_the_layouts():
    doc = (ROOT / "docs" / "envs.md").read_text()
    for mode in OBSERVATION_MODES:
        assert markdown_table(mode) in doc, f"docs/envs.md: regenerate the {mode} table"
    for f in INFO_FIELDS:
        assert f"| {f.key} |" in doc, f.key


def test_info_keys_are_the_declared_ones_in_both_envs():
    env = gym.make("SWM-v0")
    env.reset(seed=0)
    info = env.step(np.zeros(2))[4]
    venv = gym.make_vec("SWM-v0", num_envs=2)
    venv.reset(seed=0)
    vinfo = venv.step(np.zeros((2, 2)))[4]
    keys = [f.key for f in INFO_FIELDS]
    assert list(info) == keys and set(vinfo) >= set(keys)
    for f in INFO_FIELDS:  # same type: a scalar per env in the single env, (N, ...) in the vector
        v, w = np.asarray(info[f.key]), np.asarray(vinfo[f.key])
        assert w.shape == (2, *v.shape) and w.dtype.kind == v.dtype.kind, f.key


def test_reset_from_rest_follows_the_start_up_ramp():
    """spin_start_s: row 1 held, then the switching law's ramp rows (switching.spin_currents),
    then steady stepping; the commanded spin rate ramps from 0."""
    env = gym.make(
        "SWM-v0", disturbance=None, target_deg=(0.0, 0.0), horizon_steps=1400,
        max_episode_steps=1400,
    )  # fmt: skip
    obs, info = env.reset(seed=0, options={"spin_start_s": 0.05, "euler_deg": (0, 0, 0)})
    assert info["spin_rate_cmd"] == 0.0
    p = env.unwrapped.nominal_params
    sym = switching.symmetry(p.geometry)
    dt = p.timing.control_period
    ts = true_state(env)
    assert (
        np.allclose(ts.rates, 0.0)
        and abs(ts.euler[0, 2] - switching.row_detent_angles(p.geometry)[0]) < 1e-12
    )
    cmd = []
    for k in range(1300):
        theta = np.arctan2(
            obs[layout("full").index("sin_field")], obs[layout("full").index("cos_field")]
        )
        t_spin = k * dt - 0.05
        want = 0 if t_spin < -1e-12 else int(
            switching.spin_currents(np.array([t_spin]), np.array([1]), np.array([8e-3]),
                                    p.timing.ramp_time, p.geometry)[1][0]
        )  # fmt: skip
        assert abs(np.angle(np.exp(1j * (theta - switching.row_theta(sym, want))))) < 1e-6, k
        obs, _, te, _, info = env.step(np.zeros(2))
        assert not te, (k, info["termination"])
        cmd.append(info["spin_rate_cmd"])
    w = sym.psi_min / 8e-3
    assert cmd[0] == 0.0 and cmd[600] == pytest.approx(w * (601 * dt - 0.05) / 1.0, rel=1e-9)
    assert cmd[-1] == pytest.approx(w)


def test_reset_options_are_validated():
    env = gym.make("SWM-v0")
    with pytest.raises(ValueError, match="unknown key"):
        env.reset(seed=0, options={"spin_start": 0.1})
    with pytest.raises(ValueError, match="euler_deg"):
        env.reset(seed=0, options={"spin_start_s": 0.1, "euler_deg": (1, 2)})
    with pytest.raises(ValueError, match="needs spin_start_s"):
        env.reset(seed=0, options={"euler_deg": (1, 2, 3)})
    obs, _ = env.reset(seed=0, options={"euler_deg": (2.0, -1.0, 0.0)})  # spinning, set tilt
    tilt = obs[[layout("full").index("alpha"), layout("full").index("beta")]]
    assert np.degrees(tilt) == pytest.approx([2.0, -1.0], abs=0.05)
