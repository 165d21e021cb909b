"""The constrained offset-free MPC (control.mpc; docs/controllers.md, "The MPC")."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.control.context import context_from_env
from swm_gym.control.mpc import MPC, design_within, mpc_design
from swm_gym.control.registry import make_controller
from swm_gym.envs import true_state

DT = 1e-3


def _lq_gain(A, B, Q, R):
    """The infinite-horizon LQ gain by value iteration (independent of the DARE solver)."""
    P = Q.copy()
    for _ in range(20000):
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P_new = Q + A.T @ P @ (A - B @ K)
        if np.max(np.abs(P_new - P)) < 1e-13 * np.max(np.abs(P)):
            break
        P = P_new
    return K.ravel()


@pytest.mark.parametrize("qz", [0.0, 0.3])
def test_unconstrained_first_move_is_the_lq_gain(qz):
    d = mpc_design(DT, horizon=20, rho=1e-2, qv=0.0, qz=qz)
    A = np.array([[1.0, 1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    B = np.array([[1.0], [1.0], [2.0]])
    Q = np.diag([qz, 1.0, 0.0])
    if qz == 0:
        K = np.concatenate([[0.0], _lq_gain(A[1:, 1:], B[1:], Q[1:, 1:], np.array([[1e-2]]))])
    else:
        K = _lq_gain(A, B, Q, np.array([[1e-2]]))
    np.testing.assert_allclose(d.G[0], K, rtol=1e-6, atol=1e-12)
    # the physical gains: v + d = 2 s0 / dt^2
    assert d.kp == pytest.approx(2 * K[1] / DT**2) and d.kd == pytest.approx(2 * K[2] / DT)
    assert d.ki == pytest.approx(2 * K[0] / DT**3)


def test_condensed_cost_matches_a_rollout():
    """1/2 s'Hs + (F x0)'s + const is the horizon's cost of the model rolled out step by step."""
    d = mpc_design(DT, horizon=6, rho=0.1, qv=0.2, qz=0.3)
    rng = np.random.default_rng(0)
    A = np.array([[1.0, 1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    B = np.array([1.0, 1.0, 2.0])
    Q = np.diag([0.3, 1.0, 0.2])
    x0 = rng.normal(size=3)

    def rollout_cost(s):
        x, c = x0, 0.0
        for i, si in enumerate(s):
            x = A @ x + B * si
            c += (x @ d.P @ x if i == len(s) - 1 else x @ Q @ x) + 0.1 * si * si
        return c

    c0 = rollout_cost(np.zeros(6))
    for _ in range(3):
        s = rng.normal(size=6)
        assert 0.5 * s @ d.H @ s + (d.F @ x0) @ s + c0 == pytest.approx(rollout_cost(s), rel=1e-9)


def _ctx():
    env = gym.make("SWM-v1", action_mode="torque")
    ctx = context_from_env(env)
    env.close()
    return ctx


def test_box_solve_is_the_qp_optimum():
    """OSQP's plan (polished to its active set) against the same QP solved as a bounded least
    squares problem by scipy's BVLS (an exact active-set method): 1/2 s'Hs + q's =
    1/2 |R s + R^-T q|^2 + const, H = R'R."""
    from scipy.optimize import lsq_linear

    mpc = MPC(_ctx())
    d = mpc.design
    x0 = np.array([0.0, 0.05, 0.0])  # a 3 deg error: the unconstrained plan leaves the box
    lo, hi = -1e-3, 1e-3
    s_unc = -d.G @ x0
    assert s_unc.min() < lo or s_unc.max() > hi
    s = mpc.solve_box(x0, lo, hi, np.zeros(d.horizon))
    q = d.F @ x0
    R = np.linalg.cholesky(d.H).T
    ref = lsq_linear(R, -np.linalg.solve(R.T, q), bounds=(lo, hi), method="bvls", tol=1e-14).x
    assert np.all(s >= lo) and np.all(s <= hi)
    np.testing.assert_allclose(s, ref, atol=1e-7 * (hi - lo))
    assert mpc.qp_solves == 1


def test_bandwidth_within_the_scheduled_bounds():
    d = design_within(DT, 200.0, 20, 1e-2, 0.0, 0.3)
    assert math.sqrt(d.kp) == pytest.approx(200.0, rel=1e-6)
    assert d.rho > 1e-2
    free = design_within(DT, 1e6, 20, 1e-2, 0.0, 0.3)
    assert free.rho == 1e-2


def test_noisier_sensor_raises_the_input_weight():
    env = gym.make(
        "SWM-v1", action_mode="torque", observation_mode="orientation", sensor_noise_deg=0.2
    )
    ctx = context_from_env(env)
    env.close()
    assert MPC(ctx, observation_mode="orientation").rho == pytest.approx(1e-2 * 400, rel=1e-9)
    assert MPC(_ctx()).rho == pytest.approx(1e-2)


@pytest.mark.parametrize("name", ["mpc", "mpc-observer"])
def test_holds_a_large_step_and_uses_the_qp(name):
    """A 12 deg step: the box binds (OSQP solves), the action stays in range, and the tilt
    settles at the target; both backends agree."""
    mode = "full" if name == "mpc" else "orientation"
    out = {}
    for backend in ("compiled", "numpy"):
        env = gym.make(
            "SWM-v1",
            action_mode="torque",
            observation_mode=mode,
            init_tilt_deg=0.0,
            target_max_deg=12.0,
        )
        ctrl = make_controller(name, context_from_env(env), backend=backend)
        obs, _ = env.reset(seed=11)
        state = ctrl.init_state(1)
        errs = []
        for _ in range(400):
            a, state = ctrl.act(obs[None], state)
            assert np.all(np.abs(a) <= 1.0)
            obs, _, term, _, _ = env.step(a[0])
            assert not term
            ts = true_state(env)
            errs.append(np.degrees(np.hypot(*(ts.euler[0, :2] - ts.target[0]))))
        assert np.degrees(np.max(np.abs(ts.target))) > 6.0
        assert ctrl.qp_solves > 0
        assert np.sqrt(np.mean(np.square(errs[-100:]))) < 0.1
        out[backend] = np.array(errs)
        env.close()
    np.testing.assert_allclose(out["compiled"], out["numpy"], atol=2e-3)


def test_bad_options_name_the_problem():
    ctx = _ctx()
    with pytest.raises(ValueError, match="horizon"):
        MPC(ctx, horizon=0)
    with pytest.raises(ValueError, match="rho"):
        MPC(ctx, rho=-1.0)
    with pytest.raises(ValueError, match="osqp_settings"):
        MPC(ctx, osqp_settings={"eps": 1.0})
    with pytest.raises(ValueError, match="kalman_time"):
        MPC(ctx, observer_params={"kalman_time": 0.0})
