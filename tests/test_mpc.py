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


A3 = np.array([[1.0, 1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
B3 = np.array([1.0, 1.0, 2.0])


@pytest.mark.parametrize("qz", [0.0, 0.3])
def test_unconstrained_first_move_is_the_lq_gain(qz):
    d = mpc_design(DT, horizon=20, rho=1e-2, qv=0.0, qz=qz)
    Q = np.diag([qz, 1.0, 0.0])
    R = np.array([[1e-2]])
    if qz == 0:
        K = np.concatenate([[0.0], _lq_gain(A3[1:, 1:], B3[1:, None], Q[1:, 1:], R)])
    else:
        K = _lq_gain(A3, B3[:, None], Q, R)
    np.testing.assert_allclose(-d.Ls[0], K, rtol=1e-6, atol=1e-12)
    # the physical gains: v + d = 2 s0 / dt^2
    assert d.kp == pytest.approx(2 * K[1] / DT**2) and d.kd == pytest.approx(2 * K[2] / DT)
    assert d.ki == pytest.approx(2 * K[0] / DT**3)


def _rollout_cost(d, x0, s, Q):
    """The horizon's cost of the plan s, the model rolled out step by step."""
    x, c = x0, 0.0
    for i, si in enumerate(s):
        x = A3 @ x + B3 * si
        c += (x @ d.P @ x if i == len(s) - 1 else x @ Q @ x) + d.rho * si * si
    return c


def test_prestabilized_plan_and_its_cost_match_a_rollout():
    """s = Ls x0 + Ms c: with c = 0 the LQ law rolled out; for any c the horizon's cost is
    that of c = 0 plus weight |c|^2 (the terminal weight is the Riccati solution)."""
    d = mpc_design(DT, horizon=6, rho=0.1, qv=0.2, qz=0.3)
    Q = np.diag([0.3, 1.0, 0.2])
    K = -d.Ls[0]
    rng = np.random.default_rng(0)
    x0 = rng.normal(size=3)
    x, s_lq = x0, []
    for _ in range(6):
        s_lq.append(-K @ x)
        x = A3 @ x + B3 * s_lq[-1]
    np.testing.assert_allclose(d.Ls @ x0, s_lq, rtol=1e-10, atol=1e-12)
    c0 = _rollout_cost(d, x0, d.Ls @ x0, Q)
    for _ in range(3):
        c = rng.normal(size=6)
        cost = _rollout_cost(d, x0, d.Ls @ x0 + d.Ms @ c, Q)
        assert cost == pytest.approx(c0 + d.weight * c @ c, rel=1e-9)


def _ctx():
    env = gym.make("SWM-v1", action_mode="torque")
    ctx = context_from_env(env)
    env.close()
    return ctx


def test_box_solve_is_the_qp_optimum():
    """DAQP's plan (min |c|^2 under the box on Ls x0 + Ms c) meets the KKT conditions with its
    multipliers, equals the same QP solved by scipy's BVLS in the plan's variables, no
    feasible perturbation of it costs less, and a warm start from its multipliers gives it
    again."""
    from scipy.optimize import lsq_linear

    mpc = MPC(_ctx())
    d = mpc.design
    x0 = np.array([0.0, 0.01, 0.0])  # a 0.6 deg error: the unconstrained plan leaves the box
    lo, hi = -1e-4, 1e-4
    s_lq = d.Ls @ x0
    assert s_lq.min() < lo or s_lq.max() > hi
    s, lam = mpc.solve_box(x0, lo, hi)
    assert np.all(s >= lo) and np.all(s <= hi)
    M, w = d.Ms, hi - lo
    c = np.linalg.solve(M, s - s_lq) / w  # DAQP's variables: min 1/2 |c|^2
    # its KKT conditions with its multipliers: c + M' lam = 0, lam > 0 only on rows at the
    # upper bound, < 0 only on rows at the lower bound
    g = M @ c * w + s_lq
    upper, lower = (
        np.isclose(g, hi, rtol=0, atol=1e-9 * w),
        np.isclose(g, lo, rtol=0, atol=1e-9 * w),
    )
    assert upper.any() and lower.any()
    np.testing.assert_allclose(c + M.T @ lam, 0.0, atol=1e-9 * np.abs(c).max())
    assert (
        np.all(lam[~(upper | lower)] == 0) and np.all(lam[upper] >= 0) and np.all(lam[lower] <= 0)
    )
    # the same QP in the plan's own variables, a bounded least-squares problem (|c| =
    # |M^-1 (s - s_lq)|, the box on s), by scipy's BVLS
    Minv = np.linalg.inv(M)
    ref = lsq_linear(Minv, Minv @ s_lq, bounds=(lo, hi), method="bvls", tol=1e-14)
    np.testing.assert_allclose(s, ref.x, rtol=0, atol=1e-9 * w)
    c = c * w
    rng = np.random.default_rng(1)
    for _ in range(200):  # feasible perturbations of the plan cost more (|c| grows)
        other = np.clip(s + rng.normal(scale=1e-4, size=d.horizon), lo, hi)
        c_other = np.linalg.solve(M, other - s_lq)
        assert c_other @ c_other >= c @ c * (1 - 1e-9)
    s2, _ = mpc.solve_box(x0, lo, hi, lam)
    np.testing.assert_allclose(s2, s, rtol=0, atol=1e-12)
    assert mpc.qp_solves == 2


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
def test_holds_a_torque_step_at_the_limit_and_uses_the_qp(name):
    """A step torque above 3 N m: the box binds (DAQP solves), the action stays in range, the
    tilt settles within 0.1 deg; both backends agree."""
    mode = "full" if name == "mpc" else "orientation"
    out = {}
    for backend in ("compiled", "numpy"):
        env = gym.make("SWM-v1", action_mode="torque", observation_mode=mode,
                       disturbance="step", disturbance_max=4.0, horizon_steps=600)  # fmt: skip
        ctrl = make_controller(name, context_from_env(env), backend=backend)
        obs, _ = env.reset(seed=12)
        state = ctrl.init_state(1)
        errs = []
        for _ in range(600):
            a, state = ctrl.act(obs[None], state)
            assert np.all(np.abs(a) <= 1.0)
            obs, _, term, _, info = env.step(a[0])
            assert not term
            ts = true_state(env)
            errs.append(np.degrees(np.hypot(*(ts.euler[0, :2] - ts.target[0]))))
        assert np.linalg.norm(info["privileged_external_torque"]) > 3.0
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
    with pytest.raises(ValueError, match="kalman_time"):
        MPC(ctx, observer_params={"kalman_time": 0.0})
