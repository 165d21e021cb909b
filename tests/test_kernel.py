"""The compiled hot path agrees with the numpy reference core."""

import numpy as np
import pytest

from swm_gym.envs.layout import layout
from swm_gym.physics import switching
from swm_gym.physics.dynamics import RotorState, euler_rates, rk4_step
from swm_gym.physics.dynamics_nb import rk4_period
from swm_gym.physics.geometry import quat_from_euler_xyz, quat_to_euler_xyz, quat_to_matrix
from swm_gym.physics.geometry_nb import euler_state
from swm_gym.physics.torque import inverse_torque, torque_matrix
from swm_gym.physics.torque_curve import calibrated_curve, load_curve
from swm_gym.physics.torque_nb import g_table, kernel_params


def _table_eval(tb, c):
    n = tb.shape[0]
    x = np.sqrt(np.maximum(1 - np.abs(c), 0)) * n
    i = np.minimum(x.astype(int), n - 1)
    x = x - i
    return tb[i, 0] + x * (tb[i, 1] + x * (tb[i, 2] + x * tb[i, 3]))


@pytest.mark.parametrize(
    "curve", [calibrated_curve(), load_curve("air_core"), load_curve("iron_core")]
)
def test_g_table_matches_curve(curve):
    c = np.linspace(-1, 1, 400001)
    g = curve.g(c)
    assert np.max(np.abs(_table_eval(g_table(curve), c) - g)) <= 1e-8 * np.max(np.abs(g))


def _random(rng, B):
    q = quat_from_euler_xyz(rng.uniform([-0.3, -0.3, -np.pi], [0.3, 0.3, np.pi], (B, 3)))
    w = rng.uniform(-20, 20, (B, 3))
    return q, w, rng.uniform(-1, 1, (B, 10)), rng.uniform(-0.05, 0.05, (B, 3))


def test_rk4_period_matches_numpy_reference(params, rng):
    B = 16
    q, w, u, T = _random(rng, B)
    kp = kernel_params(params)
    qk, wk = q.copy(), w.copy()
    st = RotorState(q, w)
    I = np.tile(params.rotor.inertia, (B, 1))
    fr = np.tile(params.rotor.friction_axes, (B, 1))
    for _ in range(50):
        st = rk4_step(st, u, T, params, 4)
        rk4_period(qk, wk, u, T, I, fr, np.ones(B), kp, 4, params.timing.control_period)
    assert np.max(np.abs(qk - st.quat)) < 1e-9
    assert np.max(np.abs(wk - st.omega_body)) < 1e-7  # rad/s, |w| ~ 20


def test_rk4_period_serial_equals_parallel_and_per_rotor_params(params, rng):
    B = 80
    q, w, u, T = _random(rng, B)
    kp = kernel_params(params)
    I = np.tile(params.rotor.inertia, (B, 1)) * rng.uniform(0.9, 1.1, (B, 1))
    fr = rng.uniform(0.01, 0.03, (B, 3))
    sc = rng.uniform(0.9, 1.1, B)
    a = (q.copy(), w.copy())
    b = (q.copy(), w.copy())
    rk4_period(*a, u, T, I, fr, sc, kp, 4, 1e-3, parallel=False)
    rk4_period(*b, u, T, I, fr, sc, kp, 4, 1e-3, parallel=True)
    # the same arithmetic per rotor, but not bitwise: with FMA contraction allowed (FASTMATH
    # "contract") LLVM's vectorized loop bodies and their scalar remainders may contract
    # differently, and which iterations take which path depends on the alignment of the
    # scratch arrays; once in a full-suite run the two entry points differed in the last bits
    # (never in isolation, 500 repetitions). 1e-12 is far below anything physical.
    assert np.max(np.abs(a[0] - b[0])) <= 1e-12 and np.max(np.abs(a[1] - b[1])) <= 1e-10
    # rotor 3 with its own parameters equals a one-rotor call
    c = (q[3:4].copy(), w[3:4].copy())
    rk4_period(*c, u[3:4], T[3:4], I[3:4], fr[3:4], sc[3:4], kp, 4, 1e-3)
    assert np.array_equal(c[0][0], a[0][3])


def test_euler_state_matches_reference(rng):
    q, w, _, _ = _random(rng, 50)
    es = euler_state(q, w)
    a, r = euler_rates(RotorState(q, w))
    assert np.allclose(es[:, :3], quat_to_euler_xyz(q), atol=1e-12)
    assert np.allclose(es[:, 3:], r, atol=1e-10)
    assert np.allclose(a, es[:, :3], atol=1e-12)


@pytest.mark.parametrize("allocator", ["exact", "redistribute"])
def test_env_currents_follow_switching_and_inverse_model(allocator):
    import gymnasium as gym

    import swm_gym  # noqa: F401

    env = gym.make("SWM-v0", disturbance=None, allocator=allocator)
    env.reset(seed=0)
    task = env.unwrapped._task
    p = env.unwrapped.nominal_params
    rows = switching.switching_rows(p.geometry)
    seen = []
    for k in range(80):
        q_before = task.state.quat.copy()
        a = np.array([0.3 * np.sin(k / 7), -0.2])
        info = env.step(a)[4]
        row = (task.state.row0[0] + (k // task.consts.sps)) % 10
        seen.append(row)
        g = p.geometry
        K = torque_matrix(quat_to_matrix(q_before), g.stator_axes, g.rotor_axes, p.curve)
        s = env.unwrapped.cfg.torque_scale
        T_d = np.array([[s * a[0], s * a[1], 0.0]])
        ref = inverse_torque(K, T_d, -1 - rows[row][None], 1 - rows[row][None], method=allocator)
        # the kernel's K reads g from its spline table (~1e-9 of the peak)
        assert np.max(np.abs(info["currents"] - (ref.u[0] + rows[row]))) < 1e-8
        # the observed switching field is the row the next period applies
        obs = env.unwrapped._task.observe()[0]
        lay = layout("full")
        theta = np.arctan2(obs[lay.index("sin_field")], obs[lay.index("cos_field")])
        nxt = (task.state.row0[0] + ((k + 1) // task.consts.sps)) % 10
        assert abs(np.angle(np.exp(1j * (theta - switching.row_theta(task.sym, nxt))))) < 1e-6
    # one row per 8 ms switching interval, advancing by one (level 1)
    steps = np.diff(seen) % 10
    assert set(steps.tolist()) == {0, 1}
    assert (np.flatnonzero(steps) + 1).tolist() == list(range(8, 80, 8))


def test_orientation_mode_allocates_at_the_sensed_pose():
    """Fairness (issue 11): with orientation-only observations the torque-mode driver allocates
    at the measured pose (the policy's own measurement), not the true one; the old behaviour
    stays behind privileged_allocation=True."""
    import gymnasium as gym

    import swm_gym  # noqa: F401
    from swm_gym.physics.geometry import euler_xyz_to_matrix

    kw = {"observation_mode": "orientation", "disturbance": None, "sensor_noise_deg": 0.5}
    for privileged in (False, True):
        env = gym.make("SWM-v0", privileged_allocation=privileged, **kw)
        obs, _ = env.reset(seed=2)
        task = env.unwrapped._task
        p = env.unwrapped.nominal_params
        g = p.geometry
        rows = switching.switching_rows(g)
        for k in range(20):
            st = task.state
            row = (st.row0[0] + (st.k[0] // task.consts.sps)) % 10
            o = layout("orientation")
            measured = np.array(
                [
                    obs[o.index("alpha_meas")],
                    obs[o.index("beta_meas")],
                    np.arctan2(obs[o.index("sin_gamma_meas")], obs[o.index("cos_gamma_meas")]),
                ],
                dtype=float,
            )  # float32 obs: compare to 1e-5
            true = st.euler[0, :3].copy()
            q_true = st.quat.copy()
            a = np.array([0.3 * np.sin(k / 5), -0.2])
            info = env.step(a)[4]
            s = env.unwrapped.cfg.torque_scale
            T_d = np.array([[s * a[0], s * a[1], 0.0]])
            R = euler_xyz_to_matrix(measured[None]) if not privileged else quat_to_matrix(q_true)
            K = torque_matrix(R, g.stator_axes, g.rotor_axes, p.curve)
            ref = inverse_torque(K, T_d, -1 - rows[row][None], 1 - rows[row][None],
                                 method="exact")  # fmt: skip
            assert np.max(np.abs(info["currents"] - (ref.u[0] + rows[row]))) < 2e-4, (privileged, k)
            assert np.abs(measured - true).max() > 1e-4  # the noise is there to matter
            obs = env.unwrapped._task.observe()[0]
