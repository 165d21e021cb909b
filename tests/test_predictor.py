"""The delay predictor (control.predictor): the switching rows ahead, the state it predicts
for the tick a command arrives against the true one, and what it buys under latency."""

import math

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.control.context import context_from_env
from swm_gym.control.predictor import RowTracker, _theta_ahead, _track
from swm_gym.control.registry import make_controller
from swm_gym.envs import true_state
from swm_gym.experiments.harness import evaluate
from swm_gym.experiments.scenarios import Scenario


def test_the_row_tracker_learns_the_switching_period_and_step():
    sps, step = 8, 0.3
    z = np.zeros(1)
    tr = RowTracker(z, np.zeros(1, int), np.zeros(1, int), z.copy(), np.zeros(1, bool))
    fresh = np.array([True])
    theta = 1.0
    for k in range(40):
        if k > 0 and k % sps == 3:  # switches at ticks 3, 11, 19, ...
            theta += step
        tr = _track(tr, np.array([theta]), fresh)
        fresh = np.array([False])
        if k < 11:  # fewer than two changes seen: the row is held
            assert _theta_ahead(tr, 5)[0] == pytest.approx(theta)
    # tick 39: the last switch at 35; the next ones at 43 and 51
    for j, n in ((1, 0), (3, 0), (4, 1), (11, 1), (12, 2)):
        assert _theta_ahead(tr, j)[0] == pytest.approx(theta + n * step), j


@pytest.mark.slow
@pytest.mark.parametrize("delay", [(2.0, 0), (2.0, 1)])
def test_the_prediction_is_the_state_when_the_command_arrives(delay):
    D, s = delay
    env = gym.make(
        "SWM-v1", actuation_delay=D, sensing_delay=s, disturbance=None, target_deg=[4.0, -3.0]
    )
    ctx = context_from_env(env)
    pred = make_controller("pid-predicted", ctx)
    assert (pred.D, pred.s) == (2, s)
    obs, _ = env.reset(seed=2)
    st = pred.init_state(1)
    ahead = int(D)
    made, truth = {}, {}
    for k in range(400):
        if k >= 300:
            x1, x2, *_ = pred.predict(obs[None], st)
            made[k + ahead] = np.concatenate([x1[0, :2], x2[0, :2]])
        a, st = pred.act(obs[None], st)
        obs = env.step(a[0])[0]
        ts = true_state(env)
        truth[k + 1] = np.concatenate([ts.euler[0, :2], ts.rates[0, :2]])
    ks = [k for k in made if k in truth]
    err = np.array([made[k] - truth[k] for k in ks])
    # measured: the angles within 0.0105 deg (the measured ones carry 0.01 deg of noise), the
    # rates within 5 % of their RMS; one period early or late misses by 0.036-0.042 deg and
    # 1.6-1.8 rad/s (140 % of the rates' RMS)
    assert np.sqrt(np.mean(err[:, :2] ** 2)) < math.radians(0.02)
    rates = np.array([truth[k][2:] for k in ks])
    assert np.sqrt(np.mean(err[:, 2:] ** 2)) < 0.1 * np.sqrt(np.mean(rates**2))


@pytest.mark.slow
def test_the_predictor_holds_where_the_delay_breaks_the_controller_alone():
    sc = Scenario(
        name="latency_2",
        env_kwargs={"actuation_delay": 2.0, "disturbance": "mixed", "disturbance_max": 0.2},
        episode_steps=400,
        steady_window_s=0.2,
    )
    env = gym.make("SWM-v1", **sc.env_kwargs)
    ctx = context_from_env(env)
    pols = [make_controller("pid-predicted", ctx), make_controller("pid-kalman", ctx)]
    res = evaluate(pols, sc, episodes=4, seed=10_000_100)
    p = res["policies"]
    assert p["pid-predicted"]["failure_rate"] == 0.0
    assert p["pid-predicted"]["rms_error_deg_gmean"] < 0.3
    # the delay-free design on the same episodes: fails or errs several times more
    worse = p["pid-kalman"]["rms_error_penalized_deg_gmean"]
    assert worse > 5 * p["pid-predicted"]["rms_error_penalized_deg_gmean"]


def test_the_inner_controller_is_checked():
    ctx = context_from_env(gym.make("SWM-v1"))
    with pytest.raises(ValueError, match="full-state"):
        make_controller("pid-predicted", ctx, inner="pd-observer")
    with pytest.raises(ValueError, match="full-state"):
        make_controller("pid-predicted", ctx, inner="nope")
    # any full-state controller behind the predictor
    assert make_controller("pid-predicted", ctx, inner="lqr").inner.name == "lqr"


@pytest.mark.parametrize("allocator", ["exact", "redistribute"])
def test_the_compiled_model_period_is_the_numpy_one(allocator):
    """control.observer_nb against the numpy pieces it replaces in the compiled predictor and
    the adaptive estimator: the driver's currents (context.allocate_currents of the action's
    torque on the spin row, at a pose) and the nominal model's period under them
    (HighGainObserver.predict with the held disturbance), on random poses, rates, rows and
    actions beyond the box (the clip) and near the coils' limit."""
    from swm_gym.control.context import allocate_currents, model_context, spin_row_currents
    from swm_gym.control.observer import HighGainObserver
    from swm_gym.control.observer_nb import ModelStep
    from swm_gym.envs.actuation import torque_from_action

    ctx = context_from_env(gym.make("SWM-v1", allocator=allocator))
    ref_ctx = model_context(ctx, "compiled")
    ob = HighGainObserver(ref_ctx, disturbance=True, kalman=True, substep_scale=2.0)
    step = ModelStep(ctx, ob.n_sub)
    rng = np.random.default_rng(5)
    B = 24
    x1 = np.column_stack(
        [rng.uniform(-0.3, 0.3, B), rng.uniform(-0.3, 0.3, B), rng.uniform(0.0, 6.3, B)]
    )
    x2 = np.column_stack([rng.normal(0, 3, B), rng.normal(0, 3, B), rng.uniform(10, 40, B)])
    a = rng.uniform(-1.5, 1.5, (B, 2))
    theta = rng.uniform(0.0, 20.0, B)
    d = rng.normal(0, 300, (B, 3))
    u_ref = allocate_currents(
        ref_ctx, x1, spin_row_currents(ref_ctx, theta), torque_from_action(a, ctx.torque_scale)
    )
    u = step.currents(a, theta, x1)
    assert np.abs(u_ref).max() == pytest.approx(ctx.params.coils.u_sat)  # some at the limit
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-9)
    p1, p2 = step.periods(x1, x2, u_ref, d)
    f1, f2 = ob.predict(x1, x2, u_ref, np.zeros((B, 3)), d)
    np.testing.assert_allclose(p1[0], f1, rtol=0, atol=1e-14)
    np.testing.assert_allclose(p2[0], f2, rtol=0, atol=1e-11 * np.abs(f2).max())


def _leaves(x):
    if isinstance(x, tuple):
        for y in x:
            yield from _leaves(y)
    elif x is not None:
        yield np.asarray(x)


@pytest.mark.parametrize(
    "name, latency",
    [
        ("pid-predicted", (2.0, 1)),
        ("pid-predicted", (0.0, 0)),
        ("pid-predicted-observer", (3.0, 0)),
    ],
)
def test_the_fused_kernel_is_the_composition_bit_for_bit(name, latency):
    """control.predictor_nb (one kernel for the whole act) against the composition it fuses
    (the numpy predictor around the compiled observer periods and the compiled pid-scheduled),
    in closed loop on a target step with the episodes of two envs restarted midway: the same
    actions and the same state, bit for bit."""
    D, s = latency
    envs = [gym.make("SWM-v1", actuation_delay=D, sensing_delay=s, target_deg=[10.0, -8.0])
            for _ in range(3)]  # fmt: skip
    ctx = context_from_env(envs[0])
    fused, composed = make_controller(name, ctx), make_controller(name, ctx)
    assert fused._kernel is not None
    composed._kernel = None
    obs = np.stack([e.reset(seed=300 + i)[0] for i, e in enumerate(envs)])
    sf, sc = fused.init_state(3), composed.init_state(3)
    moved = 0.0
    for k in range(160):
        af, sf = fused.act(obs, sf)
        ac, sc = composed.act(obs, sc)
        np.testing.assert_array_equal(af, ac)
        for lf, lc in zip(_leaves(sf), _leaves(sc), strict=True):
            np.testing.assert_array_equal(lf, lc)
        moved = max(moved, float(np.abs(ac).max()))
        obs = np.stack([e.step(ac[i])[0] for i, e in enumerate(envs)])
        if k == 80:
            idx = np.array([0, 2])
            for i in idx:
                obs[i] = envs[i].reset(seed=400 + i)[0]
            sf, sc = fused.restart(sf, idx), composed.restart(sc, idx)
    assert moved > 0.3  # the step was driven, not a resting loop
