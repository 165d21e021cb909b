"""The compiled controllers (control.*_nb) against their numpy reference.

The reference is the numpy path (``backend="numpy"``) on the curve the compiled code evaluates:
the kernels' spline table (physics.tabulated_curve.TabulatedCurve; control.context_nb's module
doc says why). Both controllers see the same observations of one closed loop (the env driven by
the reference's actions, autoresets and a restart of one env in between); actions must agree to
1e-9 (absolute, actions in [-1, 1]) and every state array to 1e-9 of its magnitude.
"""

import dataclasses

import gymnasium as gym
import numba
import numpy as np
import pytest

from swm_gym.control.context import context_from_env
from swm_gym.control.registry import CONTROLLERS, make_controller
from swm_gym.physics import lagrangian
from swm_gym.physics.geometry import euler_xyz_to_matrix
from swm_gym.physics.lagrangian_nb import (
    generalized_force_one,
    lagrangian_accel_one,
    mass_times_one,
)
from swm_gym.physics.tabulated_curve import TabulatedCurve
from swm_gym.physics.torque import torque_matrix

TOL = 1e-9
DUALS_TOL = 1e-6
NAMES = list(CONTROLLERS)
TORQUE_NAMES = [n for n in NAMES if CONTROLLERS[n].env_overrides.get("action_mode") == "torque"]


def _env(name, num_envs, allocator="exact", **kw):
    spec = CONTROLLERS[name]
    if spec.env_overrides.get("action_mode") == "voltage":
        return gym.make_vec("SWMPhysical-v0", num_envs=num_envs, **spec.env_overrides, **kw)
    return gym.make_vec(
        "SWM-v0", num_envs=num_envs, allocator=allocator, **spec.env_overrides, **kw
    )


def tabulated(ctx):
    """The context with the curve the compiled code evaluates (the reference's)."""
    p = ctx.params
    return dataclasses.replace(ctx, params=dataclasses.replace(p, curve=TabulatedCurve.of(p.curve)))


def _leaves(state, prefix="state"):
    """(path, array) of every array in a (nested) controller state."""
    if state is None:
        return []
    if isinstance(state, np.ndarray):
        return [(prefix, state)]
    fields = getattr(state, "_fields", None)
    items = zip(fields, state, strict=True) if fields else enumerate(state)
    return [leaf for k, v in items for leaf in _leaves(v, f"{prefix}.{k}")]


def _worst(a, b):
    """Largest |a - b| relative to the magnitude of b (exact for bool arrays)."""
    if a.dtype == bool:
        return 0.0 if np.array_equal(a, b) else np.inf
    return float(np.max(np.abs(a - b), initial=0.0) / max(np.max(np.abs(b), initial=0.0), 1e-300))


def perturbed(ctx, rel=1e-15):
    """The reference's context with the curve scaled by 1 + rel (a rounding-level change)."""
    p = ctx.params
    curve = TabulatedCurve.of(p.curve.scaled(p.curve.scale * (1.0 + rel)))
    return dataclasses.replace(ctx, params=dataclasses.replace(p, curve=curve))


def compare_rollout(name, seed, allocator="exact", steps=200, num_envs=4, episode=70, other=None):
    """Worst action and state deviations of the compiled controller (or of ``other(ctx)``)
    from the numpy reference over a closed loop of ``steps`` periods (autoresets every
    ``episode`` steps, a restart of env 1 at step 100)."""
    env = _env(name, num_envs, allocator, max_episode_steps=episode, disturbance="mixed")
    ctx = context_from_env(env)
    comp = make_controller(name, ctx) if other is None else other(ctx)
    ref = make_controller(name, tabulated(ctx), backend="numpy")
    assert ref.backend == "numpy" and (other is not None or comp.backend == "compiled")
    obs, _ = env.reset(seed=seed)
    sc, sr = comp.init_state(num_envs), ref.init_state(num_envs)
    done = np.zeros(num_envs, dtype=bool)
    worst_a = worst_s = 0.0
    where = ""
    n_reset = 0
    for k in range(steps):
        idx = np.flatnonzero(done)
        if k == 100:
            idx = np.union1d(idx, [1])
        if len(idx):
            n_reset += len(idx)
            sc, sr = comp.restart(sc, idx), ref.restart(sr, idx)
        ac, sc = comp.act(obs, sc)
        ar, sr = ref.act(obs, sr)
        assert ac.shape == ar.shape
        worst_a = max(worst_a, float(np.max(np.abs(ac - ar))))
        lc, lr = _leaves(sc), _leaves(sr)
        assert [p for p, _ in lc] == [p for p, _ in lr]
        for (path, c), (_, r) in zip(lc, lr, strict=True):
            w = _worst(c, r)
            if path.endswith(".duals"):
                # the MPC's QP multipliers (its solver's warm start; the plans they give are
                # compared through the actions): at an active-set change they move by 4e-9
                # under the 1e-15 curve perturbation and by 4e-8 between the builds
                # (mpc-adaptive, seed 0, step 115; the actions by 3e-9), so they are held
                # to 1e-6
                w *= TOL / DUALS_TOL
            if w > worst_s:
                worst_s, where = w, f"{path} at step {k}"
        obs, _, te, tr, _ = env.step(ar)
        done = te | tr
    env.close()
    assert n_reset >= num_envs + 1  # the loop did restart episodes
    return worst_a, worst_s, where


@pytest.mark.parametrize("name", NAMES)
def test_compiled_controller_equals_the_numpy_reference(name):
    wa, ws, where = compare_rollout(name, seed=11, steps=160)
    assert wa <= TOL, f"{name}: actions differ by {wa:.3g}"
    # the delay predictor is numpy in both builds (only its inner controller is compiled):
    # its Kalman disturbance state, of gain ~1e4 on the innovation, turns the inner
    # controller's 4e-10 action difference at an allocator constraint switch (step 139 here)
    # into 2e-8 of its own scale (measured); its other states stay within 1e-9. The jump-aware
    # estimate (control.jumps) does the same to the observer's x3: its jump test estimates a
    # jump as sum(rho nu) / sum(rho^2), 1 / rho_1 = 2.4e6 s^-2, so a rounding-level difference
    # of a predicted angle (1e-15 rad) is 2e-9 rad/s^2 of x3: 8.6e-9 of x3's scale at step 130
    # here (measured; the actions within 1e-11)
    amplified = name.startswith("pid-predicted") or "jump" in name
    tol = 1e-7 if amplified else TOL
    assert ws <= tol, f"{name}: states differ by {ws:.3g} ({where})"


@pytest.mark.parametrize("name", ["pid", "pid-observer", "pd-eso", "pid-scheduled", "lqr", "ol"])
def test_compiled_controller_equals_the_reference_with_the_redistributed_allocator(name):
    wa, ws, where = compare_rollout(name, seed=5, allocator="redistribute", steps=160)
    assert wa <= TOL, f"{name}: actions differ by {wa:.3g}"
    assert ws <= TOL, f"{name}: states differ by {ws:.3g} ({where})"


@pytest.mark.slow
@pytest.mark.parametrize("allocator", ["exact", "redistribute"])
@pytest.mark.parametrize("name", TORQUE_NAMES)
def test_compiled_controller_equals_the_reference_over_seeds(name, allocator):
    """1e-9, or, where the reference itself is that ill-conditioned, within 4 times the
    distance between the reference and the reference on a curve 1e-15 off (measured: only
    pd-torque-level-observer with the redistributed allocator, a loop that is unstable at
    the 1 ms period, moves by up to 9e-9 under that perturbation; the compiled path by 7e-9)."""
    # three seeds with the exact allocator, one with the redistributed one (the allocators
    # share the rest of the act; test_..._with_the_redistributed_allocator adds seed 5)
    for seed in (0, 1, 2) if allocator == "exact" else (0,):
        wa, ws, where = compare_rollout(name, seed=seed, allocator=allocator)
        if wa <= TOL and ws <= TOL:
            continue
        ra, rs, _ = compare_rollout(
            name,
            seed=seed,
            allocator=allocator,
            other=lambda ctx: make_controller(name, perturbed(ctx), backend="numpy"),
        )
        # pid-kalman-observer-constant, seed 1 (measured): five periods after the forced
        # restart of env 1 the builds' estimates agree to 1e-13, but their predictions for the
        # next period differ by 3e-6 rad/s; that period's currents put one coil 1.9e-6 A inside
        # its 1 A bound, where the exact allocator's active set decides (the compiled build
        # warm-starts it from its last working set). Actions then differ by 7e-8 and states by
        # 1.1e-7, decaying; a curve perturbation does not move a bound's activity, so the
        # reference's own spread stays at 1e-13
        tol = 3e-7 if name == "pid-kalman-observer-constant" else TOL
        assert wa <= max(tol, 4 * ra), f"{name}, seed {seed}: actions {wa:.3g} (ref. {ra:.3g})"
        assert ws <= max(tol, 4 * rs), f"{name}, seed {seed}: states {ws:.3g} ({where}; {rs:.3g})"


@pytest.mark.parametrize(
    "name",
    [
        "pid-observer",
        "pid-scheduled-observer",
        "pd-eso",
        "lqr",
        "ol",
        "ol-fourier",
        "spin-drive-voltage",
    ],
)
def test_threaded_build_is_bit_identical_to_the_serial_one(name):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here")
    num_envs = 6
    env = _env(name, num_envs, disturbance="mixed")
    ctx = context_from_env(env)
    serial = make_controller(name, ctx, num_threads=1)
    threaded = make_controller(name, ctx, num_threads=2)
    obs, _ = env.reset(seed=3)
    s1, s2 = serial.init_state(num_envs), threaded.init_state(num_envs)
    for _ in range(30):
        a1, s1 = serial.act(obs, s1)
        a2, s2 = threaded.act(obs, s2)
        assert np.array_equal(a1, a2)
        for (p, x), (_, y) in zip(_leaves(s1), _leaves(s2), strict=True):
            assert np.array_equal(x, y), p
        obs, *_ = env.step(a1)
    assert serial._kernel._fn._policies[num_envs].mode == "serial"
    assert threaded._kernel._fn._policies[num_envs].mode == "threaded"


def test_backend_is_validated_and_kept_by_with_context():
    env = _env("pid-observer", 2)
    ctx = context_from_env(env)
    with pytest.raises(ValueError, match="backend"):
        make_controller("pid-observer", ctx, backend="fortran")
    for name in ("pid-observer", "pid-scheduled", "lqr", "ol"):
        ctx = context_from_env(_env(name, 2))
        for backend in ("compiled", "numpy"):
            c = make_controller(name, ctx, backend=backend)
            new = c.with_context(dataclasses.replace(ctx, spin_rate=ctx.spin_rate / 2))
            assert new.backend == backend
            assert (new._kernel is None) == (backend == "numpy")
            if new._kernel is not None:  # the new context's spin command reaches the kernel
                assert new._kernel.model.spin_rate == ctx.spin_rate / 2


@pytest.mark.parametrize("name", ["pid-observer", "pd-eso", "pid-scheduled-observer", "lqr"])
def test_compiled_controller_equals_the_closed_form_reference(name):
    """Against the unchanged numpy path (closed-form curve, the table's ~1e-9 of the peak
    apart): still within 1e-9 (measured <= 5e-11 on actions, 1e-10 on states), and not equal
    (the two curves are really compared)."""
    env = _env(name, 4, max_episode_steps=70, disturbance="mixed")
    ctx = context_from_env(env)
    comp, ref = make_controller(name, ctx), make_controller(name, ctx, backend="numpy")
    obs, _ = env.reset(seed=2)
    sc, sr = comp.init_state(4), ref.init_state(4)
    done = np.zeros(4, dtype=bool)
    wa = ws = 0.0
    for _ in range(120):
        idx = np.flatnonzero(done)
        if len(idx):
            sc, sr = comp.restart(sc, idx), ref.restart(sr, idx)
        ac, sc = comp.act(obs, sc)
        ar, sr = ref.act(obs, sr)
        wa = max(wa, float(np.max(np.abs(ac - ar))))
        pairs = zip(_leaves(sc), _leaves(sr), strict=True)
        ws = max([ws] + [_worst(c, r) for (_, c), (_, r) in pairs])
        obs, _, te, tr, _ = env.step(ar)
        done = te | tr
    assert 0.0 < wa <= TOL and ws <= TOL, (wa, ws)


def test_tabulated_curve_is_the_kernels_table():
    """TabulatedCurve.g reproduces the kernel's torque matrix (the reference's curve), and it
    differs from the closed form by the table's accuracy only."""
    from swm_gym.control.context_nb import controller_scratch, model_consts, torque_matrix_at

    ctx = context_from_env(_env("pid", 2))
    tab = tabulated(ctx)
    m = model_consts(ctx)
    sc = controller_scratch(m.stator_cols.shape[1], m.rotor_axes.shape[0])
    rng = np.random.default_rng(0)
    g = ctx.params.geometry
    for ang in rng.uniform(-0.3, 0.3, (20, 3)) * [1, 1, 20]:
        torque_matrix_at(m, ang[0], ang[1], ang[2], sc.R, sc.r, sc.K0)
        R = euler_xyz_to_matrix(ang[None])
        K_tab = torque_matrix(R, g.stator_axes, g.rotor_axes, tab.params.curve)[0]
        K_exact = torque_matrix(R, g.stator_axes, g.rotor_axes, ctx.params.curve)[0]
        scale = np.abs(K_exact).max()
        assert np.abs(sc.K0 - K_tab).max() < 1e-14 * scale
        assert 0 < np.abs(K_tab - K_exact).max() < 1e-8 * scale


def test_lagrangian_nb_matches_the_numpy_model():
    rng = np.random.default_rng(1)
    I_a, I_t = 6.0576e-05, 3.8628e-05
    for friction in (np.array([0.02, 0.02, 0.02]), np.array([0.01, 0.01, 0.05])):
        for _ in range(50):
            q1 = rng.uniform(-0.5, 0.5, 3) * [1, 1, 10]
            q2 = rng.normal(0, 1, 3) * [5, 5, 100]
            T = rng.normal(0, 0.1, 3)
            out = np.empty(3)
            lagrangian_accel_one(q1[0], q1[1], q1[2], q2, T, I_a, I_t, friction, out)
            ref = lagrangian.lagrangian_accel(q1[None], q2[None], T[None], I_a, I_t, friction)[0]
            assert np.abs(out - ref).max() <= 1e-12 * np.abs(ref).max()
            Q = np.empty(3)
            generalized_force_one(q1[0], q1[1], T, Q)
            assert np.allclose(Q, lagrangian.generalized_force(q1[None], T[None])[0], 0, 1e-15)
            Mv = np.empty(3)
            mass_times_one(q1[1], q2, I_a, I_t, Mv)
            M = lagrangian.mass_matrix(q1[None], I_a, I_t)[0]
            assert np.allclose(Mv, M @ q2, rtol=1e-14, atol=0)


PREDICTIVE_OBSERVED = ("pid-observer", "pid-eso", "pid-eso-observer", "pid-scheduled-observer")


def _observer_of(c):
    return c.observer if hasattr(c, "observer") else c.inner.observer


def test_the_predictive_pids_coarser_prediction_changes_little():
    """Issue 14: the four predictive PIDs on an observer predict with RK4 substeps of <= 2x the
    preset's (2 per 1 ms, 1 per 0.1 ms), every other observer with the env's rule (4, 1);
    ``observer_params`` overrides it. Closed loop on the same seeded episodes the coarser
    prediction moves pid-observer's and pid-scheduled-observer's RMS error by less than 1 %
    (measured on these episodes: -0.18 % for both; docs/controllers.md, "The observer's
    prediction"), and it does move it (the option is wired through)."""
    from swm_gym.experiments.harness import evaluate, load_scenario

    for name in (*PREDICTIVE_OBSERVED, "pd-observer", "pd-eso", "pd-eso-observer"):
        coarse = name in PREDICTIVE_OBSERVED
        for period, want in ((None, 2), (1e-4, 1)):
            kw = {} if period is None else {"control_period": period}
            ctx = context_from_env(_env(name, 1, **kw))
            expected = want if coarse or period else 4
            for backend in ("numpy", "compiled"):
                c = make_controller(name, ctx, backend=backend)
                # kept by with_context (the harness and Fig. 8 rebuild controllers with it)
                new = c.with_context(dataclasses.replace(ctx, spin_rate=ctx.spin_rate / 2))
                for ctl in (c, new):
                    assert _observer_of(ctl).n_sub == expected, (name, period, backend)
                    if backend == "compiled":  # what the compiled act integrates with
                        assert ctl._kernel.consts.n_sub == expected, (name, period)
    ctx = context_from_env(_env("pid-observer", 1))
    fine = make_controller("pid-observer", ctx, observer_params={"substep_scale": 1.0})
    assert _observer_of(fine).n_sub == 4 and fine._kernel.consts.n_sub == 4
    assert _observer_of(fine.with_context(ctx)).n_sub == 4
    assert (
        _observer_of(make_controller("pid-observer", ctx, observer_params={"n_sub": 3})).n_sub == 3
    )
    assert (
        _observer_of(
            make_controller("pd-observer", ctx, observer_params={"n_sub": np.int64(3)})
        ).n_sub
        == 3
    )
    for bad in (0, -1.0, float("nan"), True, "2", 1e-12):
        with pytest.raises(ValueError, match="substep_scale"):
            make_controller("pid-observer", ctx, observer_params={"substep_scale": bad})
    for bad in (0, 2.5, True, 10**6):
        with pytest.raises(ValueError, match="n_sub"):
            make_controller("pid-observer", ctx, observer_params={"n_sub": bad})
    with pytest.raises(ValueError, match="unknown key"):
        CONTROLLERS["pid-observer"].factory(ctx, "x", observer_params={"substeps": 2})
    with pytest.raises(ValueError, match="no observer"):
        CONTROLLERS["pid"].factory(
            context_from_env(_env("pid", 1)), "x", observer_params={"n_sub": 2}
        )

    sc = dataclasses.replace(load_scenario("paper_fig9"), episode_steps=300, steady_window_s=0.1)
    for name in ("pid-observer", "pid-scheduled-observer"):
        spec = CONTROLLERS[name]
        env = gym.make(sc.env_id, **{**sc.env_kwargs, **spec.env_overrides})
        ctx = context_from_env(env)
        env.close()
        a = spec.factory(ctx, name)
        b = spec.factory(ctx, f"{name} (env's substeps)", observer_params={"substep_scale": 1.0})
        res = evaluate([a, b], sc, episodes=2, seed=2_000_000)
        ea = res["policies"][a.name]["rms_error_deg"]
        eb = res["policies"][b.name]["rms_error_deg"]
        assert 1e-7 < abs(ea / eb - 1) < 0.01, (name, ea, eb)
