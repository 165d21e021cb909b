"""The jump-aware estimate (control.jumps, ``mpc-jump``): the bank's offsets against filters run
on their own, the gain emulation through the prior, the jump test on a step, the rule that turns
it off for a coarse sensor, bad options, and the closed loop."""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

from swm_gym.control.context import context_from_env
from swm_gym.control.jumps import MIN_SNR, JumpBank, jump_snr
from swm_gym.control.mpc import MPC
from swm_gym.control.observer import ObserverState
from swm_gym.control.registry import make_controller
from swm_gym.experiments.harness import evaluate
from swm_gym.experiments.policies import make_policies
from swm_gym.experiments.suite_file import find_scenario

C = np.array([1.0, 0.0, 0.0])


def _ctx(**kw):
    env = gym.make("SWM-v1", action_mode="torque", **kw)
    ctx = context_from_env(env)
    env.close()
    return ctx


def _observer(p, fresh):
    """An ObserverState whose prediction for the tilt axes is p (B, 2, 3)."""
    B = p.shape[0]
    z = np.zeros((B, 3))
    x1, x2, x3 = z.copy(), z.copy(), z.copy()
    x1[:, :2], x2[:, :2], x3[:, :2] = p[..., 0], p[..., 1], p[..., 2]
    return ObserverState(z, z.copy(), z.copy(), x1, x2, fresh, z.copy(), x3)


def _prior(ob):
    return np.stack([ob.pred_x1[:, :2], ob.pred_x2[:, :2], ob.pred_x3[:, :2]], axis=-1)


def _linear_run(bank, d_of_k, steps, sigma, seed):
    """The bank in front of a linear kernel (correct with L_0, predict with the bank's Phi) on
    the linear plant driven by the disturbance acceleration d_of_k(k) (B, 2): returns the
    posteriors (steps, B, 2, 3), the bank's states and the measurements."""
    rng = np.random.default_rng(seed)
    B = 3
    x = np.zeros((B, 2, 3))
    p = np.zeros((B, 2, 3))
    st = bank.init_state(B)
    fresh = np.ones(B, dtype=bool)
    posts, states, ys = [], [], []
    L0 = bank.L_kernel
    for k in range(steps):
        x[..., 2] = d_of_k(k)
        y = x[..., 0] + sigma * rng.normal(size=(B, 2))
        ob, st = bank.correct(st, _observer(p, fresh), y)
        pc = _prior(ob)
        post = pc + L0 * (y - pc[..., 0])[..., None]
        if fresh.any():
            post[fresh] = 0.0
            post[fresh, :, 0] = y[fresh]
        fresh = np.zeros(B, dtype=bool)
        posts.append(post)
        states.append(st)
        ys.append(y)
        x = np.einsum("aij,baj->bai", bank.Phi, x)
        p = np.einsum("aij,baj->bai", bank.Phi, post)
    return np.array(posts), states, np.array(ys)


def test_the_offsets_are_the_other_designs_run_on_their_own():
    """With the slowest design always running, posterior + offset k equals design k's own
    steady-state filter on the same measurements (linear plant: the offsets are exact)."""
    ctx = _ctx()
    bank = JumpBank(ctx, kappa=1e9, threshold=1e9)  # never switch, never correct a jump
    sigma = math.radians(0.01)
    steps = 120
    posts, states, ys = _linear_run(bank, lambda k: 3000.0 * (k > 40), steps, sigma, 1)
    for j in range(1, len(bank.times)):
        xk = np.zeros_like(posts[0])
        xk[..., 0] = ys[0]
        for k in range(1, steps):
            pk = np.einsum("aij,baj->bai", bank.Phi, xk)
            xk = pk + bank.L[:, j] * (ys[k] - pk[..., 0])[..., None]
            got = posts[k] + states[k].off[:, :, j]
            assert np.allclose(got, xk, rtol=1e-9, atol=1e-9 * np.abs(xk).max())
    assert np.all(states[-1].sel == 0)


def test_the_prior_shift_makes_the_kernel_correct_with_the_running_design():
    """A prior shifted by (I - L_0 C)^-1 (L_s - L_0) nu gives the kernel's L_0 correction the
    result p + L_s nu."""
    ctx = _ctx()
    bank = JumpBank(ctx, threshold=1e9)
    rng = np.random.default_rng(2)
    B, K = 4, len(bank.times)
    p = rng.normal(size=(B, 2, 3)) * [1e-3, 1e-1, 1e2]
    y = p[..., 0] + rng.normal(size=(B, 2)) * 1e-4
    st = bank.init_state(B)
    avg = np.zeros((B, 2, K))
    avg[:, :, :3] = 100.0  # designs 0-2 inconsistent: design 3 runs
    st = st._replace(avg=avg, age=np.full(B, 50))
    ob, st = bank.correct(st, _observer(p, np.zeros(B, dtype=bool)), y)
    assert np.all(st.sel == 3)
    pc = _prior(ob)
    post = pc + bank.L_kernel * (y - pc[..., 0])[..., None]
    want = p + bank.L[:, 3] * (y - p[..., 0])[..., None]
    assert np.allclose(post, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_the_jump_test_finds_a_step_and_its_size():
    """A step of the disturbance acceleration (the design torque's) under the slowest design:
    the test fires within two periods of it and estimates its size within 25 % (one period's
    noise: sigma / rho_1 is 8 % of it) and within 5 % from 20 periods on; the slowest design
    alone is still more than 50 % off 6 periods after the jump."""
    ctx = _ctx()
    D = 0.2 / ctx.params.rotor.I_t
    sigma = math.radians(0.01)
    jump_at = 60

    def d(k):
        return D * (k >= jump_at)

    bank = JumpBank(ctx, kappa=1e9, share=1.0)  # the slowest design runs: the test alone acts
    posts, _, _ = _linear_run(bank, d, 100, sigma, 3)
    plain = JumpBank(ctx, kappa=1e9, threshold=1e9)
    slow, _, _ = _linear_run(plain, d, 100, sigma, 3)
    # the first measurement that sees the jump is the one after its period (k = jump_at + 1)
    seen = posts[jump_at + 2, :, :, 2]
    assert np.all(np.abs(seen - D) < 0.25 * D), seen / D
    assert np.all(np.abs(posts[jump_at + 20 :, :, :, 2] - D) < 0.05 * D)
    assert np.all(np.abs(slow[jump_at + 6, :, :, 2] - D) > 0.5 * D)
    assert np.all(np.abs(posts[jump_at + 6, :, :, 2] - D) < 0.25 * D)
    # no jump before it: the estimate stays within the noise's reach of zero
    assert np.all(np.abs(posts[20:jump_at, :, :, 2]) < 0.05 * D)


def test_the_bank_runs_only_where_the_sensor_resolves_a_period_of_torque():
    ctx = _ctx()
    assert jump_snr(ctx) > MIN_SNR  # v1's 0.01 deg: ~15 noise SDs per period
    coarse = _ctx(sensor_noise_deg=0.1)
    assert jump_snr(coarse) < MIN_SNR
    assert MPC(ctx, jumps=True).jumps_active
    m = MPC(coarse, jumps=True)
    assert not m.jumps_active and m.init_state(2).jumps is None
    assert not MPC(ctx).jumps_active


@pytest.mark.parametrize(
    "kw, msg",
    [
        ({"times": (1.0, 3.0)}, "times"),
        ({"times": ()}, "times"),
        ({"times": (3.0, -1.0)}, "times"),
        ({"window": 0}, "window"),
        ({"window": 2.5}, "window"),
        ({"forget": 1.0}, "forget"),
        ({"threshold": float("nan")}, "threshold"),
        ({"kappa": 0}, "kappa"),
        ({"clip": True}, "clip"),
        ({"share": 0.0}, "share"),
        ({"share": 1.5}, "share"),
        ({"max_rate": -1.0}, "max_rate"),
    ],
)
def test_bad_options_are_refused_by_name(kw, msg):
    with pytest.raises(ValueError, match=msg):
        JumpBank(_ctx(), **kw)


def test_bad_mpc_options_are_refused():
    ctx = _ctx()
    with pytest.raises(ValueError, match="jumps"):
        MPC(ctx, jumps="yes")
    with pytest.raises(TypeError):
        MPC(ctx, jumps={"bogus": 1})
    with pytest.raises(ValueError, match="kalman_time"):
        MPC(ctx, jumps=True, observer_params={"kalman_time": 3.0})
    m = make_controller("mpc-jump", ctx)
    with pytest.raises(ValueError, match="envs"):
        m.act(np.zeros((3, 40)), m.init_state(2))


def test_mpc_jump_rejects_step_torques_better_than_mpc():
    """The stress suite's nominal task with step torques only (4 tuning episodes): mpc-jump's
    steady error is below 0.7 x mpc's (measured 0.012 against 0.021 deg on 16)."""
    base = find_scenario("stress:nominal")
    sc = dataclasses.replace(base, env_kwargs={**base.env_kwargs, "disturbance": "step"})
    res = evaluate(make_policies(["mpc", "mpc-jump"], sc), sc, episodes=4, seed=10_000_000)
    err = {n: np.mean([e["rms_error_deg"] for e in m["episodes"]])
           for n, m in res["policies"].items()}  # fmt: skip
    assert err["mpc-jump"] < 0.7 * err["mpc"], err


def test_a_diverged_estimate_is_left_alone_and_restarts_the_bank():
    """A prediction whose tilt rate is beyond any physical one (a lost loop) gets no correction
    and its env's bank starts afresh; the other envs are corrected as usual."""
    ctx = _ctx()
    bank = JumpBank(ctx)
    B = 3
    p = np.zeros((B, 2, 3))
    p[1, 0, 1] = 5e3  # env 1: 5000 rad/s
    st = bank.init_state(B)._replace(age=np.full(B, 50))
    y = np.full((B, 2), 1e-3)  # a large innovation everywhere
    ob, st = bank.correct(st, _observer(p, np.zeros(B, dtype=bool)), y)
    out = _prior(ob)
    assert np.array_equal(out[1], p[1]) and st.age[1] == 0
    assert not np.allclose(out[0], p[0]) and st.age[0] == 51


def test_a_lost_loop_runs_to_its_end_without_an_error():
    """Three periods of latency, which the MPC does not predict: mpc-jump loses these episodes
    (the predictor's job) and runs to the end without an error (8 tuning episodes, where the
    estimate once overflowed into a NaN pose and DAQP once met a diverged plan)."""
    sc = find_scenario("stress:latency_3")
    res = evaluate(make_policies(["mpc-jump"], sc), sc, episodes=8, seed=10_000_000)
    for m in res["policies"].values():
        assert m["failure_rate"] > 0.5


def test_the_correction_applies_its_share_and_pauses_when_firing_too_often():
    """One fired jump moves the prior by share x D e_m; while the firing rate is above
    max_rate, a jump as large is left to the bank."""
    ctx = _ctx()
    B = 2
    p = np.zeros((B, 2, 3))
    y = np.zeros((B, 2))
    y[:, 0] = 2e-3  # a 10-sigma innovation on alpha
    out = {}
    for share in (1.0, 0.7):
        bank = JumpBank(ctx, share=share, kappa=1e9)
        st = bank.init_state(B)._replace(age=np.full(B, 50))
        st = st._replace(rate=np.array([[0.0, 0.0], [0.5, 0.5]]))  # env 1 fires too often
        ob, _ = bank.correct(st, _observer(p, np.zeros(B, dtype=bool)), y)
        out[share] = _prior(ob)
    plain = JumpBank(ctx, kappa=1e9, threshold=1e9)
    ob, _ = plain.correct(plain.init_state(B)._replace(age=np.full(B, 50)),
                          _observer(p, np.zeros(B, dtype=bool)), y)  # fmt: skip
    base = _prior(ob)
    shift = {k: v[0, 0] - base[0, 0] for k, v in out.items()}
    assert np.linalg.norm(shift[1.0]) > 0
    assert np.allclose(shift[0.7], 0.7 * shift[1.0], rtol=1e-9)
    assert np.allclose(out[1.0][1], base[1]) and np.allclose(out[0.7][1], base[1])


def test_mpc_jump_holds_a_plant_30_percent_stronger_than_its_model():
    """The torque curve 1.3 x the model's (4 tuning episodes of the nominal task): mpc-jump
    keeps every episode below 0.5 deg (measured 0.23 deg on 8; with the whole jump applied
    and no pause, 1.6-1.8 deg)."""
    base = find_scenario("stress:nominal")
    kw = {**base.env_kwargs, "plant_scale": {"curve_scale": 1.3}}
    sc = dataclasses.replace(base, env_kwargs=kw)
    res = evaluate(make_policies(["mpc-jump"], sc), sc, episodes=4, seed=10_000_000)
    eps = res["policies"]["mpc-jump"]["episodes"]
    assert all(e["rms_error_deg"] is not None and e["rms_error_deg"] < 0.5 for e in eps), eps
