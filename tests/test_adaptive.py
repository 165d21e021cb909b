"""The adaptive bank (control.adaptive; docs/controllers.md, "The adaptive MPC")."""

from __future__ import annotations

import math
from typing import NamedTuple

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.control.adaptive import (
    Adaptive,
    GainEstimator,
    _merge,
    scaled_context,
    select,
)
from swm_gym.control.context import (
    allocate_currents,
    context_from_env,
    spin_row_currents,
    unpack_obs,
)
from swm_gym.control.mpc import MPC_KALMAN_TIME, rotor_kalman_time
from swm_gym.control.observer import KALMAN_DISTURBANCE_TIME, HighGainObserver
from swm_gym.control.predictor import Predicted
from swm_gym.control.registry import make_controller
from swm_gym.envs import true_state
from swm_gym.envs.actuation import torque_from_action
from swm_gym.envs.layout import layout

CLEAN = {"sensor_model": "privileged", "disturbance": None}


@pytest.mark.parametrize(
    "plant, gain, damping",
    [({"curve_scale": 2.0}, 2.0, 1.0), ({"inertia": 0.5}, 2.0, 2.0), ({"friction": 2.0}, 1.0, 2.0)],
)
def test_scaled_context_is_the_scaled_plant(plant, gain, damping):
    """The curve and inertia and friction errors are one gain and one damping factor: the
    scaled model predicts the true plant's period exactly (to the integrators' error, 1e-3
    of the increment), where the nominal model misses by > 10 %; and the scaled context's
    allocation gives the env's currents for the same action."""
    env = gym.make("SWM-v1", plant_scale=plant, **CLEAN)
    ctx = context_from_env(env)
    scaled = scaled_context(ctx, gain, damping)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    err = {"scaled": [], "nominal": []}
    inc = []
    for _ in range(100):
        ts = true_state(env)
        x1, x2 = ts.euler.copy(), ts.rates.copy()
        a = rng.uniform(-0.3, 0.3, size=(1, 2))
        theta = unpack_obs(obs[None], "full").theta
        pred = {}
        for label, c in (("scaled", scaled), ("nominal", ctx)):
            u_spin = spin_row_currents(c, theta)
            u = allocate_currents(c, x1, u_spin, torque_from_action(a, c.torque_scale))
            pred[label] = (HighGainObserver(c, n_sub=4).predict(x1, x2, u, np.zeros((1, 3)))[0], u)
        np.testing.assert_allclose(pred["scaled"][1], pred["nominal"][1], atol=1e-6)
        obs, *_ = env.step(a[0])
        x_next = true_state(env).euler
        inc.append(x_next[0, :2] - x1[0, :2])
        for label in err:
            err[label].append(pred[label][0][0, :2] - x_next[0, :2])
    size = np.sqrt(np.mean(np.square(inc)))
    assert np.sqrt(np.mean(np.square(err["scaled"]))) < 1e-3 * size
    assert np.sqrt(np.mean(np.square(err["nominal"]))) > 0.1 * size


def _run(plant, steps=300, seed=10_000_000, name="mpc-adaptive", **kw):
    env = gym.make("SWM-v1", plant_scale=plant, disturbance_max=0.2, **kw)
    ctrl = make_controller(name, context_from_env(env))
    obs, _ = env.reset(seed=seed)
    state = ctrl.init_state(1)
    errs = []
    for _ in range(steps):
        a, state = ctrl.act(obs[None], state)
        obs, _, term, _, info = env.step(a[0])
        errs.append(info["tilt_error_deg"])
        if term:
            break
    return ctrl, state, np.array(errs), term


@pytest.mark.parametrize(
    "plant, gain, damping",
    [
        ({}, 1.0, 1.0),
        ({"inertia": 0.5}, 2.0, 2.0),
        ({"inertia": 0.5, "curve_scale": 1.5}, 3.0, 2.0),
    ],
)
def test_estimator_identifies_gain_and_damping(plant, gain, damping):
    """With v1's sensors and 0.2 N m of mixed torques, in 0.3 s: the gain within 2 %, the
    damping factor within 5 % (the spin drive's own motion identifies them)."""
    _, state, _, term = _run(plant)
    assert not term
    assert abs(state.estimator.g[0] / gain - 1.0) < 0.02
    assert abs(state.estimator.h[0] / damping - 1.0) < 0.05


def test_holds_the_3x_corner_where_the_mpc_oscillates():
    """Inertia 0.5x, curve 1.5x (3x the gain): the nominal MPC fails or leaves 0.5 deg; the
    adaptive bank holds within 0.2 deg and runs a member for about that gain."""
    plant = {"inertia": 0.5, "curve_scale": 1.5}
    _, _, e_mpc, term = _run(plant, steps=600, name="mpc")
    assert term or np.sqrt(np.mean(np.square(e_mpc[-300:]))) > 0.5
    ctrl, state, e, term = _run(plant, steps=600)
    assert not term
    assert np.sqrt(np.mean(np.square(e[-300:]))) < 0.2
    g = ctrl.grid[state.member[0, 0]]
    assert 2.6 < g < 3.4


def test_the_gate_keeps_the_gain_outside_moves():
    """A tilt innovation teaches the gain during a move only (the spin's always: both
    observations here have the same spin angle, so only the tilt's can differ)."""
    env = gym.make("SWM-v1", **CLEAN)
    est = GainEstimator(context_from_env(env))
    lay = layout("full")
    obs, _ = env.reset(seed=0)
    theta = unpack_obs(obs[None], "full").theta
    state, y = est.update(est.init_state(1), obs[None])
    for _ in range(3):  # a pushed rotor: the tilt's prediction now depends on the gain
        state = est.propagate(state, y, theta, np.full((1, 2), 0.5))
        state, y = est.update(state, obs[None])
    pred = est.propagate(state, y, theta, np.full((1, 2), 0.5))
    for far, moving in ((0.0, False), (math.radians(5.0), True)):
        gains = []
        for innovation in (0.0, 1e-3):
            ob = obs.copy()
            ob[lay.index("beta")] += innovation
            ob[lay.index("alpha_target")] = ob[lay.index("alpha")] + far
            ob[lay.index("beta_target")] = ob[lay.index("beta")]
            gains.append(est.update(pred, ob[None])[0].g[0])
        assert (abs(gains[1] - gains[0]) > 1e-9) == moving


class _Inner(NamedTuple):
    a: np.ndarray
    b: tuple


def test_select_and_merge_are_inverse():
    B = 5
    s = _Inner(np.arange(B * 2.0).reshape(B, 2), (np.arange(B), 7.0))
    rows = np.array([1, 3])
    part = select(s, rows, B)
    np.testing.assert_array_equal(part.a, s.a[rows])
    assert part.b[1] == 7.0
    back = _merge(s, _Inner(part.a + 100, (part.b[0] + 100, 7.0)), rows, B)
    np.testing.assert_array_equal(back.a[rows], s.a[rows] + 100)
    np.testing.assert_array_equal(back.a[[0, 2, 4]], s.a[[0, 2, 4]])


def test_latency_puts_the_predictor_in_each_member():
    """Declared latency: each member is the predictor, the estimator buffers the commands not
    yet acting and re-initialises while the env repeats its reset observation (the sensing
    delay); the estimate stays at the nominal plant's."""
    env = gym.make("SWM-v1", actuation_delay=2.0)
    ctrl = make_controller("mpc-adaptive", context_from_env(env))
    assert isinstance(ctrl.member(ctrl.nominal, ctrl.nominal), Predicted)
    assert ctrl.estimator.n_buf == 2
    _, state, e, term = _run({}, steps=200, actuation_delay=2.0, sensing_delay=1)
    assert not term and np.all(np.isfinite(e))
    assert ctrl.estimator.n_start == 1 and state.estimator.actions.shape == (1, 3, 2)
    assert abs(state.estimator.g[0] - 1.0) < 0.02 and abs(state.estimator.h[0] - 1.0) < 0.05


def test_the_members_are_designed_for_the_rotor():
    """The members' Kalman design time: mpc's 3 s on SWM-v1's rotor, and on the physical rotor
    (114x heavier) the time that gives the same gains, 3 s / 114^2, in each member's MPC and,
    under latency, in the predictor's inner MPC (its own observer keeps its design); ``mpc``
    keeps 3 s on every rotor."""
    v1 = context_from_env(gym.make("SWM-v1"))
    assert rotor_kalman_time(v1) == MPC_KALMAN_TIME
    ctrl = make_controller("mpc-adaptive", v1)
    assert ctrl.member(ctrl.nominal, ctrl.nominal).observer.kalman_time == MPC_KALMAN_TIME
    phys = context_from_env(gym.make("SWMPhysical-v1"))
    kt = rotor_kalman_time(phys)
    assert kt == pytest.approx(MPC_KALMAN_TIME * (v1.params.rotor.I_t / phys.params.rotor.I_t) ** 2)
    assert 2e-4 < kt < 3e-4
    ctrl = make_controller("mpc-adaptive", phys)
    member = ctrl.member(ctrl.nominal, 0)
    assert member.observer.kalman_time == pytest.approx(kt)
    nominal = make_controller("mpc-adaptive", v1).member(ctrl.nominal, 0).observer
    np.testing.assert_allclose(member.observer.L, nominal.L, rtol=1e-9)  # the same gains
    assert make_controller("mpc", phys).observer.kalman_time == MPC_KALMAN_TIME
    late = context_from_env(gym.make("SWMPhysical-v1", actuation_delay=2.0))
    member = make_controller("mpc-adaptive", late).member(ctrl.nominal, ctrl.nominal)
    assert isinstance(member, Predicted)
    assert member.inner.observer.kalman_time == pytest.approx(kt)
    assert member.observer.kalman_time == KALMAN_DISTURBANCE_TIME


def test_bad_options_name_the_problem():
    env = gym.make("SWM-v1")
    ctx = context_from_env(env)
    with pytest.raises(ValueError, match="grid"):
        make_controller("mpc-adaptive", ctx, grid=(2.0, 4.0, 5))
    with pytest.raises(ValueError, match="hysteresis"):
        make_controller("mpc-adaptive", ctx, hysteresis=0.2)
    with pytest.raises(ValueError, match="gate_deg"):
        make_controller("mpc-adaptive", ctx, estimator_params={"gate_deg": -1.0})
    with pytest.raises(TypeError, match="unknown"):
        make_controller("mpc-adaptive", ctx, estimator_params={"unknown": 1.0})
    with pytest.raises(ValueError, match="inner"):
        make_controller("mpc-adaptive", ctx, inner="spin-drive-voltage")
    with pytest.raises(ValueError, match="observation_mode"):
        make_controller("mpc-adaptive", ctx, inner="mpc-observer")
    assert isinstance(make_controller("mpc-adaptive", ctx), Adaptive)


def test_a_lost_filter_starts_again():
    """Absurd or non-finite estimates (a plant far from the model) restart the filter at the
    measurement, as after a reset, instead of propagating overflow."""
    env = gym.make("SWM-v1", **CLEAN)
    est = GainEstimator(context_from_env(env))
    obs, _ = env.reset(seed=0)
    state, y = est.update(est.init_state(2), np.stack([obs, obs]))
    theta = unpack_obs(np.stack([obs, obs]), "full").theta
    state = est.propagate(state, y, theta, np.zeros((2, 2)))
    x2 = state.x2.copy()
    x2[0, 0] = 1e6
    state = state._replace(x2=x2, g=np.array([7.0, 1.0]))
    new, _ = est.update(state, np.stack([obs, obs]))
    assert new.g[0] == 1.0 and new.x2[0, 0] == 0.0
    np.testing.assert_allclose(new.x1[0, :2], unpack_obs(obs[None], "full").angles[0])
    assert np.all(np.isfinite(new.P))


def test_the_compiled_model_step_is_the_numpy_one():
    """GainEstimator's model step (control.observer_nb) against its numpy predict, on random
    poses, rates, currents, gains, damping factors and disturbances: the same RK4 of the scaled
    Lagrangian to rounding; a wrong sign of the damping factor or the gain would miss by far
    more (checked: h = 1 instead of h moves the rates by > 1e-3)."""
    ctx = context_from_env(gym.make("SWM-v1"))
    est = GainEstimator(ctx, backend="compiled")
    assert est.step is not None
    assert GainEstimator(ctx, backend="numpy").step is None
    rng = np.random.default_rng(3)
    B = 16
    x1 = np.column_stack(
        [rng.uniform(-0.3, 0.3, B), rng.uniform(-0.3, 0.3, B), rng.uniform(0.0, 6.3, B)]
    )
    x2 = np.column_stack([rng.normal(0, 3, B), rng.normal(0, 3, B), rng.uniform(10, 40, B)])
    u = rng.uniform(-1, 1, (B, ctx.params.geometry.m_s))
    d = rng.normal(0, 300, (B, 3))
    g, h = rng.uniform(0.3, 3, (2, B))
    p1, p2 = est.step.periods(x1, x2, u, d, np.stack([g, np.ones(B)]), np.stack([h, h]))
    f1, f2 = est.predict(x1, x2, u, g[:, None], h[:, None], d)
    np.testing.assert_allclose(p1[0], f1, rtol=0, atol=1e-14)
    np.testing.assert_allclose(p2[0], f2, rtol=0, atol=1e-11 * np.abs(f2).max())
    n2 = est.predict(x1, x2, u, np.ones((B, 1)), h[:, None], d)[1]
    np.testing.assert_allclose(p2[1], n2, rtol=0, atol=1e-11 * np.abs(n2).max())
    wrong = est.predict(x1, x2, u, g[:, None], np.ones((B, 1)), d)[1]
    assert np.abs(wrong - f2).max() > 1e-3
