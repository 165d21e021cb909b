"""The physical preset and SWMPhysical-v0 (docs/model.md, "The physical plant")."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.envs.config import TaskConfig
from swm_gym.physics import mass_properties as MP
from swm_gym.physics import rotor_friction as rf
from swm_gym.physics.params import PRESETS, physical
from swm_gym.physics.spin import run_open_loop_spin
from swm_gym.physics.torque_curve import load_curve


def test_physical_preset_numbers_are_the_models():
    """The shipped numbers are what the build's mass properties and friction model give."""
    p = physical()
    m = MP.mass_properties()
    assert p.rotor.I_t == pytest.approx(m.I_t, rel=1e-12)
    assert p.rotor.I_a == pytest.approx(m.I_a, rel=1e-12)
    assert p.rotor.mass == pytest.approx(m.mass, rel=1e-12)
    np.testing.assert_allclose(
        p.rotor.friction_axes, [rf.C_TILT, rf.C_TILT, rf.C_SPIN_AT_187_5_RPM], rtol=1e-12
    )
    assert p.curve == load_curve("iron_core")
    assert PRESETS["physical"]().name == "physical"
    # 114x / 71x Table 3: the shell and shaft dominate
    assert 100 < p.rotor.I_t / PRESETS["default"]().rotor.I_t < 130


def test_iron_core_detents_are_tilt_unstable():
    """Why SWMPhysical-v0 spins up with the tilt locked: at zero tilt every switching row's
    detent has a negative tilt stiffness with the iron-core curve (and none with the
    calibrated one)."""
    iron = rf.row_stiffness(load_curve("iron_core"))
    assert np.all(np.min(iron.tilt, axis=-1) < 0)
    cal = rf.row_stiffness(PRESETS["default"]().curve)
    assert np.all(np.min(cal.tilt, axis=-1) > 0)


def _spin_rates(env_id, steps=2000, **kw):
    env = gym.make(env_id, disturbance=None, target_deg=(0.0, 0.0), max_episode_steps=steps, **kw)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    w = []
    for _ in range(steps):
        _, _, term, _, info = env.step(a)
        assert not term
        w.append(info["spin_rate"])
    return np.array(w)


def test_physical_spin_at_187_5_rpm_never_reverses():
    """2 s at 187.5 rpm, the switching drive through the coil model: the spin rate stays
    within a few % of 19.63 rad/s and never reverses. With Table 3's inertia (SWM-v0) it rings
    through every step and runs backwards in about a third of the samples."""
    w = _spin_rates("SWMPhysical-v0")
    assert np.all(w > 0)
    assert np.all(np.abs(w / (187.5 * math.pi / 30) - 1) < 0.05)
    w0 = _spin_rates("SWM-v0")
    assert np.mean(w0 < 0) > 0.25


def test_physical_spin_map_rows():
    """docs/spin_map.md (physical): open loop from rest with the coil model, 8 ms steps:
    187.5 rpm keeps the speed but falls over (the unstable tilt), 562.5 rpm holds (the
    gyroscopic stiffening of the spin)."""
    run = run_open_loop_spin(
        physical(), np.array([1, 3]), np.full(2, 8e-3), 2.5, coil_dynamics=True
    )
    assert not run.held[0] and run.max_tilt_deg[0] > 20
    assert abs(run.mean_rate[0] / run.target_rate[0] - 1) < 0.01
    assert run.held[1] and run.max_tilt_deg[1] < 0.05


def test_physical_env_passes_the_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check

    for kw in ({}, {"action_mode": "voltage"}, {"observation_mode": "orientation"}):
        env = gym.make("SWMPhysical-v0", **kw)
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check(env.unwrapped)
        if kw.get("action_mode") == "voltage":
            assert env.action_space.shape == (10,)
            assert env.observation_space.shape == (23,)


def test_voltage_mode_spin_drive_holds_the_spin():
    """The digital current loop (control.voltage.SpinDrive) keeps the rotor in step for 1 s
    through the coil model; zero voltages lose it."""
    from swm_gym.control.context import context_from_env
    from swm_gym.control.voltage import SpinDrive

    env = gym.make_vec(
        "SWMPhysical-v0",
        num_envs=3,
        action_mode="voltage",
        disturbance=None,
        target_deg=(0.0, 0.0),
        max_episode_steps=1000,
    )
    obs, _ = env.reset(seed=4)
    drive = SpinDrive(context_from_env(env))
    kp, ki = drive.gains
    ep = physical().electrical
    a = math.exp(-ep.resistance * 1e-3 / ep.inductance)
    assert kp == pytest.approx(a / ((1 - a) / ep.resistance)) and ki == 0.0
    s = drive.init_state(3)
    for _ in range(1000):
        act, s = drive.act(obs, s)
        obs, _, term, _, info = env.step(act)
        assert not term.any()
        assert np.all(np.abs(info["sync_lag"]) < 0.5)
    assert np.all(info["tilt_error_deg"] < 0.5)
    env0 = gym.make(
        "SWMPhysical-v0", action_mode="voltage", disturbance=None, max_episode_steps=1000
    )
    env0.reset(seed=4)
    lost = False
    for _ in range(1000):
        _, _, term, _, info = env0.step(np.zeros(10, np.float32))
        if term:
            lost = info["termination"] == 2
            break
    assert lost


def test_params_by_preset_name():
    assert TaskConfig(params="physical").params.name == "physical"
    with pytest.raises(ValueError, match="unknown preset 'bogus'"):
        TaskConfig(params="bogus")
    with pytest.raises(ValueError, match="params: must be"):
        TaskConfig(params=3)
