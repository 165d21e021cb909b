"""The period-matched torque (control.feedback.period_torque: the ripple cancellation) and the
Kalman extended-state observer (control.observer.kalman_eso_gains): the torque held over a
period ends it where the constant acceleration asked for would, on the true plant, better
than the midpoint rule; the Kalman gains solve the filter's Riccati equation."""

import math

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.control.context import (
    PERIOD_NODES,
    context_from_env,
    spin_row_currents,
    to_action,
    unpack_obs,
)
from swm_gym.control.feedback import period_torque, predictive_torque
from swm_gym.control.observer import KALMAN_MIN_NOISE, kalman_eso_gains
from swm_gym.control.registry import make_controller
from swm_gym.physics.lagrangian import mass_matrix


def test_the_nodes_weigh_the_end_position():
    # sum c a(s) = 2 int_0^1 (1 - s) a(s) ds, exactly for polynomials of degree <= 4
    for k in range(5):
        got = sum(c * s**k for s, c in PERIOD_NODES)
        assert got == pytest.approx(2.0 / ((k + 1) * (k + 2)), rel=1e-12)


def _one_period_errors(n: int = 20) -> dict[str, np.ndarray]:
    """From n states along a tilted episode (6, -5 deg; the true plant is the nominal one,
    sensed exactly), each torque rule's end-of-period tilt error [rad] against
    q0 + q0' dt + v dt^2 / 2 for a tilt acceleration v of +-(800, -600) rad/s^2, both rules
    applied from the same restored state."""
    kw = {"disturbance": None, "sensor_model": "privileged", "target_deg": [6.0, -5.0]}
    env = gym.make("SWM-v1", **kw)
    task = env.unwrapped._task
    ctx = context_from_env(env)
    dt, r = ctx.dt, ctx.params.rotor
    pid = make_controller("pid-scheduled", ctx)
    obs, _ = env.reset(seed=4)
    st = pid.init_state(1)
    errs: dict[str, list[float]] = {"period": [], "midpoint": []}
    for k in range(300 + n):
        if k >= 300:
            o = unpack_obs(obs[None], "full")
            ang0 = np.concatenate([o.angles, o.gamma[:, None]], axis=1)
            rates = np.concatenate([o.rates, o.spin_rate[:, None]], axis=1)
            u_spin = spin_row_currents(ctx, o.theta)
            v = np.array([[800.0, -600.0]]) * (1 if k % 2 else -1)
            want = o.angles + dt * o.rates + 0.5 * dt * dt * v
            Q = np.einsum("bij,bj->bi", mass_matrix(ang0, r.I_a, r.I_t)[:, :2, :2], v)
            saved = task.get_state()
            for rule, T in (
                ("period", period_torque(ctx, ang0, rates, u_spin, v)),
                ("midpoint", predictive_torque(ctx, ang0, rates, u_spin, Q)),
            ):
                task.set_state(*saved)
                got = unpack_obs(env.step(to_action(ctx, T)[0])[0][None], "full").angles
                errs[rule].append(float(np.max(np.abs(got - want))))
            task.set_state(*saved)
        a, st = pid.act(obs[None], st)
        obs = env.step(a[0])[0]
    return {rule: np.array(e) for rule, e in errs.items()}


def test_the_period_matched_torque_lands_where_the_acceleration_asks():
    e = _one_period_errors()
    # the midpoint rule misses the spin's acceleration through M13 = I_a sin beta and the
    # torque's change over the period (mean 1.7e-3 rad here); the period-matched torque
    # lands within 7e-5 rad on average (measured), the rest from its predicted trajectory
    assert e["period"].mean() < 0.1 * e["midpoint"].mean()
    assert e["period"].max() < 0.4e-3  # below the asked displacement itself (0.4 mrad)


def _riccati_by_iteration(sigma, q, dt):
    Phi = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    W = np.zeros((3, 3))
    W[2, 2] = q * q * dt
    P = np.eye(3)
    for _ in range(200_000):  # the filter's covariance, predicted, to its fixed point
        S = C @ P @ C.T + sigma**2
        Pn = Phi @ (P - P @ C.T @ C @ P / S) @ Phi.T + W
        if np.allclose(Pn, P, rtol=1e-13, atol=0):
            break
        P = Pn
    return (P @ C.T / (C @ P @ C.T + sigma**2)).ravel()


@pytest.mark.parametrize("sigma_deg", [0.01, 0.2])
def test_kalman_gains_are_the_filters_fixed_point(sigma_deg):
    sigma, q, dt = math.radians(sigma_deg), 5e4, 1e-3
    L, E = kalman_eso_gains(sigma, q, dt)
    assert np.allclose(L, _riccati_by_iteration(sigma, q, dt), rtol=1e-6)
    assert np.max(np.abs(np.linalg.eigvals(E))) < 1  # a stable estimator
    # more noise, less trust in the measurement
    assert kalman_eso_gains(2 * sigma, q, dt)[0][0] < L[0]
    with pytest.raises(ValueError, match="sigma"):
        kalman_eso_gains(0.0, q, dt)


def test_the_kalman_observer_reads_the_sensors_declared_noise():
    quiet = make_controller("pid-kalman", context_from_env(gym.make("SWM-v1")))
    noisy = make_controller(
        "pid-kalman", context_from_env(gym.make("SWM-v1", sensor_noise_deg=0.2))
    )
    ob_q, ob_n = quiet.inner.observer, noisy.inner.observer
    assert ob_q.measurement_noise == pytest.approx(math.radians(0.01))
    assert ob_n.measurement_noise == pytest.approx(math.radians(0.2))
    assert ob_n.L[0] < ob_q.L[0]
    # v0's full state is exact: the context declares no noise, the observer assumes the floor
    ctx0 = context_from_env(gym.make("SWM-v0"))
    assert ctx0.sensor_noise == 0.0
    v0 = make_controller("pid-kalman", ctx0)
    assert v0.inner.observer.measurement_noise == KALMAN_MIN_NOISE


def test_an_observer_for_a_constant_torque_is_below_the_papers_observer_row():
    """Issue 30's orientation-only Table 8 goal at the env's 1 ms period: the paper's case is a
    constant torque, and the Kalman observer designed for one (the bound drifting over 1e4 s)
    estimates it with error poles at 211 rad/s instead of 667, so less of the 0.01 deg sensor
    noise reaches the tilt: below the paper's PD + observer row (0.05 / 0.04 deg), where the
    default design for random torques is not (beta 0.050)."""
    from swm_gym.experiments.reproduce import table8_runs

    rows, _, _ = table8_runs(
        2000,
        None,
        {"const": "pid-kalman-observer-constant", "default": "pid-kalman-observer"},
    )
    const, default = rows["const"], rows["default"]
    assert not const["failed"]
    assert const["alpha_deg"] < 0.05 and const["beta_deg"] < 0.04
    assert default["beta_deg"] > 0.04 > const["beta_deg"]
    assert abs(const["alpha_offset_deg"]) < 1e-3 and abs(const["beta_offset_deg"]) < 1e-3
    ctx = context_from_env(gym.make("SWM-v0", observation_mode="orientation"))
    ob = make_controller("pid-kalman-observer-constant", ctx).inner.observer
    poles = -np.log(np.abs(np.linalg.eigvals(ob.error_matrix))) / ctx.dt
    assert poles.max() == pytest.approx(211, rel=0.02)
