"""Switching in closed simulation (default preset, |u_m| = 1, dt_s = 8 ms, 1 s ramp)."""

import math

import numpy as np
import pytest

from swm_gym.physics.spin import max_spin_torque, run_open_loop_spin


@pytest.fixture(scope="module")
def run_8ms(params):
    levels = np.arange(1, 6)
    return run_open_loop_spin(params, levels, np.full(5, 8e-3), duration=2.5)


@pytest.mark.slow
def test_level1_187rpm_held_and_tilt_stable(run_8ms):
    target = 187.5 * math.pi / 30
    assert run_8ms.target_rate[0] == pytest.approx(target)
    assert abs(run_8ms.mean_rate[0] / target - 1) < 0.01
    # started 0.2 deg off: open-loop stable spin, the tilt never grows past it
    assert np.max(run_8ms.tilt_deg[:, 0]) < 0.5
    assert run_8ms.held[0]


@pytest.mark.slow
def test_levels_2_and_3_held(run_8ms):
    for i in (1, 2):
        assert abs(run_8ms.mean_rate[i] / run_8ms.target_rate[i] - 1) < 0.01
        assert np.max(run_8ms.tilt_deg[:, i]) < 0.5
        assert run_8ms.held[i]


@pytest.mark.slow
def test_levels_4_and_5_are_lost_as_measured(run_8ms):
    """Measured (docs/spin_map.md): at dt_s = 8 ms the fine-stepped ramp brings both up to
    speed, but after the shift to the coarse level n = 4 (144 deg electrical per step) the
    tilt is excited and the rotor tumbles out of the workspace while still spinning, and
    n = 5 (rows 1 and 6 alternate: a 180 deg step, no direction of rotation) falls out of
    step and tumbles. The same levels are held at dt_s = 4 ms (test below)."""
    assert not run_8ms.held[3] and not run_8ms.held[4]
    assert np.max(run_8ms.tilt_deg[:, 3]) > 20.0
    assert np.max(run_8ms.tilt_deg[:, 4]) > 20.0
    assert abs(run_8ms.mean_rate[4]) < 0.5 * run_8ms.target_rate[4]


@pytest.mark.slow
def test_levels_4_and_5_are_held_at_4ms(params):
    """Measured: at dt_s = 4 ms (250 Hz stepping, above all three natural frequencies) n = 4
    (1500 rpm) and n = 5 (1875 rpm, a single-phase synchronous drive once at speed) hold."""
    run = run_open_loop_spin(params, np.array([4, 5]), np.full(2, 4e-3), duration=2.5)
    assert np.all(run.held)
    assert np.allclose(run.mean_rate / run.target_rate, 1.0, atol=0.01)


def test_drag_limit_is_below_coil_capability_at_paper_speed(params):
    # 187.5 rpm needs c w = 0.39 N m of the ~9.8 N m the coils can give about Z
    assert params.rotor.friction * 187.5 * math.pi / 30 < 0.1 * max_spin_torque(params)
