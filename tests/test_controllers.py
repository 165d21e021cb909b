"""The paper's controllers and the stronger one: observer, model cross-checks, signs, order."""

import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_metrics_close

from swm_gym.control.context import (
    allocate_currents,
    context_from_env,
    spin_row_currents,
    unpack_obs,
)
from swm_gym.control.feedback import PD
from swm_gym.control.observer import HighGainObserver, observer_discrete_gains, observer_gains
from swm_gym.control.open_loop import FourierLaw, load_fourier_law, push_pull_inclination
from swm_gym.control.registry import CONTROLLERS, make_controller
from swm_gym.envs import true_state
from swm_gym.envs.actuation import torque_from_action
from swm_gym.experiments.harness import Scenario, evaluate, make_policies

CLEAN = {"disturbance": None, "init_tilt_deg": 0.0, "target_deg": (5.0, 0.0)}


def _env(**kw):
    return gym.make("SWM-v0", **{**CLEAN, **kw})


def test_observer_gains_are_the_papers_and_discrete_form_is_stable():
    h1, h2 = observer_gains(5.0, 5.0, 0.01)
    assert (h1, h2) == (500.0, 50000.0)
    s = np.sort(np.roots([1.0, h1, h2]).real)
    assert s == pytest.approx([-361.8034, -138.1966], abs=1e-3)  # the paper's -3.62, -1.38 x100
    for dt in (1e-3, 5e-4, 2.5e-4):
        _, E = observer_discrete_gains(h1, h2, dt)
        z = np.sort(np.abs(np.linalg.eigvals(E)))
        assert z == pytest.approx(np.sort(np.exp(s * dt)), rel=1e-9)
        assert z.max() < 1.0
    ctx = context_from_env(_env(observation_mode="orientation"))
    assert HighGainObserver(ctx).spectral_radius == pytest.approx(np.exp(-138.1966e-3), rel=1e-6)


def test_observer_error_converges_on_a_known_trajectory():
    """Double integrator driven by a known acceleration, observer started 0.1 rad and 5 rad/s
    off: the error decays geometrically at the designed rate."""
    ctx = context_from_env(_env(observation_mode="orientation"))
    ob = HighGainObserver(ctx)
    dt = ctx.dt
    x1 = np.zeros((1, 3))
    x2 = np.array([[1.0, -2.0, 20.0]])
    st = ob.init_state(1)
    st = st._replace(x1=x1 + 0.1, x2=x2 + 5.0, fresh=np.zeros(1, bool))
    errs = []
    for k in range(150):
        a = np.array([[np.sin(30 * k * dt), 300.0 * np.cos(7 * k * dt), 0.0]])
        st = st._replace(pred_x1=st.x1 + dt * st.x2 + 0.5 * dt * dt * a, pred_x2=st.x2 + dt * a)
        x1 = x1 + dt * x2 + 0.5 * dt * dt * a
        x2 = x2 + dt * a
        st = ob.update(st, x1)
        errs.append(np.abs(st.x2 - x2).max())
    # slowest discrete pole exp(-138.2 dt) = 0.871: 5 rad/s * 0.871^150 ~ 5e-9
    assert errs[-1] < 1e-6 and errs[-1] < errs[100] < errs[50] < errs[5]


def test_observer_tracks_the_rates_of_the_spinning_rotor():
    """Orientation-only, 0.01 deg noise: the estimated Euler rates (which ring at +-50 rad/s
    with the stepping) follow the true ones to a few percent."""
    env = _env(observation_mode="orientation")
    pol = make_controller("pd-tuned-observer", context_from_env(env))
    obs, _ = env.reset(seed=0)
    state = pol.init_state(1)
    err, true = [], []
    for k in range(300):
        rates = true_state(env).rates[0]
        a, state = pol.act(obs[None], state)
        if k >= 50:
            err.append(state.observer.x2[0] - rates)
            true.append(rates)
        obs, *_ = env.step(a[0])
    rms_err = np.sqrt(np.mean(np.square(err), axis=0))
    rms_true = np.sqrt(np.mean(np.square(true), axis=0))
    assert np.all(rms_err < 0.05 * rms_true), (rms_err, rms_true)


def test_nominal_model_prediction_matches_the_env_kernel():
    """Two independent integrations: the observer's numpy Lagrangian RK4 (Euler angles) from
    the true state with the applied currents vs the env's compiled quaternion kernel."""
    env = _env()
    ctx = context_from_env(env)
    pol = make_controller("pd-tuned", ctx)
    ob = HighGainObserver(ctx)
    obs, _ = env.reset(seed=0)
    state = pol.init_state(1)
    worst = 0.0
    for _ in range(40):
        s0 = true_state(env)
        a, state = pol.act(obs[None], state)
        obs, _, _, _, info = env.step(a[0])
        x1, x2 = ob.predict(s0.euler, s0.rates, info["currents"][None], np.zeros((1, 3)))
        s1 = true_state(env)
        es1 = np.concatenate([s1.euler[0], s1.rates[0]])
        dg = (x1[0, 2] - es1[2] + np.pi) % (2 * np.pi) - np.pi
        worst = max(worst, np.abs(x1[0, :2] - es1[:2]).max(), abs(dg))
        assert np.abs(x2[0] - es1[3:]).max() < 1e-4 * max(1.0, np.abs(es1[3:]).max())
    assert worst < 1e-6  # both RK4 at 0.25 ms substeps; their truncation errors differ


def test_controller_allocation_is_the_envs():
    env = _env()
    ctx = context_from_env(env)
    pol = make_controller("ol", ctx)
    obs, _ = env.reset(seed=1)
    state = pol.init_state(1)
    for _ in range(20):
        o = unpack_obs(obs[None], "full")
        a, state = pol.act(obs[None], state)
        T = torque_from_action(a, ctx.torque_scale)
        u = allocate_currents(
            ctx, np.concatenate([o.angles, o.gamma[:, None]], 1), spin_row_currents(ctx, o.theta), T
        )
        obs, _, _, _, info = env.step(a[0])
        assert np.allclose(u[0], info["currents"], atol=1e-6)


def _hold(name, steps=600, T_ext=None):
    # the controllers' designs on their design assumption, v0's exact full state (v1's
    # measured state: docs/envs.md, "Versions")
    sc = Scenario(
        name="t",
        env_id="SWM-v0",
        env_kwargs=dict(CLEAN),
        external_torque=T_ext,
        episode_steps=steps,
        steady_window_s=0.25,
    )
    return evaluate(make_policies([name], sc), sc, episodes=1, seed=0)["policies"][name]


def test_open_loop_holds_the_target_on_average_and_its_sign_matters():
    """OL brings the spinning rotor to alpha = 5 deg (mean within 0.3 deg, the stepping
    ripple aside); spin-only stays at zero tilt; a sign error in the feed-forward would
    push the rotor the other way."""
    ol = _hold("ol")
    spin = _hold("spin-only")
    assert ol["ss_offset_deg"] < 0.3 and ol["failure_rate"] == 0.0
    assert spin["ss_offset_deg"] > 4.5


def test_stronger_controller_removes_the_constant_torque_offset():
    m = _hold("pid", steps=1500, T_ext=(0.05, 0.0, 0.0))
    ol = _hold("ol", steps=1500, T_ext=(0.05, 0.0, 0.0))
    assert m["ss_offset_deg"] <= 0.01 and m["failure_rate"] == 0.0
    assert ol["ss_offset_alpha_deg"] > 0.1  # OL cannot reject an unknown torque
    assert m["max_ss_error_deg"] < 0.5 * ol["max_ss_error_deg"]


def test_pd_gains_are_validated_and_modes_checked():
    ctx = context_from_env(_env())
    with pytest.raises(ValueError, match="kp"):
        PD(ctx, kp=float("nan"))
    with pytest.raises(ValueError, match="observation_mode='orientation'"):
        PD(ctx, observer=True)
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("bogus", ctx)
    with pytest.raises(ValueError, match="action_mode='current'"):
        make_controller("ol-fourier", ctx)
    pol = make_controller("pd", ctx)
    with pytest.raises(ValueError, match="13 entries"):
        pol.act(np.zeros((1, 10)), pol.init_state(1))


def test_fourier_law_shipped_data_is_what_the_script_fits(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "fit_inclination_law.py"
    spec = importlib.util.spec_from_file_location("fit_law", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "law.json"
    assert mod.main(["--out", str(out)]) == 0
    fitted = json.loads(out.read_text())
    shipped = load_fourier_law().to_dict()
    # the product's coefficients are ill-determined (the f_j2 basis is nearly collinear on
    # (0, 10] deg, so c_j0 is of order 1e6 with cancelling d_j1, as in the paper's Tables 6-7);
    # the law itself is determined: compare its values
    ab, bb = np.meshgrid(np.radians(np.arange(-180, 180, 7.0)), np.radians(np.arange(1, 11.0)))
    f_new = FourierLaw.from_dict(fitted)(ab.ravel(), bb.ravel())
    f_old = FourierLaw.from_dict(shipped)(ab.ravel(), bb.ravel())
    assert np.abs(f_new - f_old).max() < 1e-3  # LM on the ill-conditioned basis: ~1e-4

    # the law reproduces the exact push-pull inverse to its recorded rms error
    law = load_fourier_law()
    ctx = context_from_env(_env(action_mode="current"))
    t = np.radians([[3.0, 0.0], [0.0, -4.0], [2.0, 2.0]])
    from swm_gym.physics.geometry import xyz_to_zyz

    zyz = xyz_to_zyz(np.concatenate([t, np.zeros((3, 1))], 1))
    exact = push_pull_inclination(ctx, t)
    approx = law(zyz[:, 0], zyz[:, 1])
    assert np.sqrt(np.mean((approx - exact) ** 2)) < 3 * max(fitted["rms_fit_error"])
    bad = dict(shipped, a=[[1.0, 2.0]])
    with pytest.raises(ValueError, match="shape"):
        FourierLaw.from_dict(bad)
    with pytest.raises(ValueError, match="expected keys"):
        FourierLaw.from_dict({**shipped, "zz": 1})


@pytest.mark.slow  # end-to-end (make test-fast skips it; CI runs it)
def test_every_controller_is_deterministic_and_single_equals_vector():
    sc = Scenario(
        name="short",
        env_kwargs={"disturbance": "mixed"},
        episode_steps=120,
        steady_window_s=0.05,
    )
    # the voltage-mode drive needs the coil model: it runs on the physical plant
    phys = dataclasses.replace(sc, env_id="SWMPhysical-v0")
    for scen, names in (
        (sc, [n for n in CONTROLLERS if n != "spin-drive-voltage"]),
        (phys, ["spin-drive-voltage", "pid-scheduled"]),
    ):
        a = evaluate(make_policies(names, scen), scen, episodes=2, seed=3)
        b = evaluate(make_policies(names, scen), scen, episodes=2, seed=3)
        c = evaluate(make_policies(names, scen), scen, episodes=2, seed=3, vector=False)
        assert a["policies"] == b["policies"]
        for n in names:
            assert_metrics_close(a["policies"][n], c["policies"][n], rel=1e-7, abs_=1e-9, where=n)


@pytest.mark.parametrize("name", ["pid", "pid-observer", "ol"])
def test_controllers_keep_no_hidden_state(name):
    """State goes in and comes out: the same (obs, state) gives the same action however often
    it is asked, a controller object serves two batches at once, and restart clears only the
    envs it names."""
    env = gym.make_vec("SWM-v0", num_envs=2, **CLEAN)
    spec = CONTROLLERS[name]
    env = gym.make_vec("SWM-v0", num_envs=2, **{**CLEAN, **spec.env_overrides})
    pol = make_controller(name, context_from_env(env))
    obs, _ = env.reset(seed=5)
    s = pol.init_state(2)
    for _ in range(5):
        a, s = pol.act(obs, s)
        obs, *_ = env.step(a)
    a1, s1 = pol.act(obs, s)
    a2, _ = pol.act(obs, s)  # same input state -> same output
    assert np.array_equal(a1, a2)
    other = pol.init_state(2)
    pol.act(obs, other)  # another batch in between changes nothing of the first
    a3, _ = pol.act(obs, s)
    assert np.array_equal(a1, a3)
    if name != "ol":
        r = pol.restart(s1, np.array([1]))
        assert np.array_equal(r.integral[0], s1.integral[0]) and not r.integral[1].any()
        assert np.any(s1.integral[1])
