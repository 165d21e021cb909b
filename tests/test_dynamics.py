import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from swm_gym.physics.dynamics import (
    RotorState,
    angular_momentum_stator,
    derivatives,
    euler_rates,
    kinetic_energy,
    make_state,
    rk4_step,
)
from swm_gym.physics.geometry import quat_from_euler_xyz, quat_to_euler_xyz
from swm_gym.physics.lagrangian import lagrangian_accel
from swm_gym.physics.switching import row_detent_angles, spin_currents, symmetry


def _frictionless(params):
    return dataclasses.replace(params, rotor=dataclasses.replace(params.rotor, friction=0.0))


def _random_state(rng, B, tilt=0.3, rate=20.0):
    q1 = rng.uniform([-tilt, -tilt, -np.pi], [tilt, tilt, np.pi], size=(B, 3))
    w = rng.uniform(-rate, rate, size=(B, 3))
    return RotorState(quat_from_euler_xyz(q1), w)


def test_make_state_and_euler_rates_round_trip(rng):
    q1 = rng.uniform(-0.3, 0.3, (10, 3))
    q2 = rng.uniform(-5, 5, (10, 3))
    a, b = euler_rates(make_state(q1, q2))
    assert np.allclose(a, q1) and np.allclose(b, q2)


def test_batch_equals_single_calls(params, rng):
    B = 64
    st = _random_state(rng, B)
    u = rng.uniform(-1, 1, (B, 10))
    T = rng.uniform(-0.05, 0.05, (B, 3))
    out = rk4_step(st, u, T, params, 10)
    for b in range(B):
        one = rk4_step(
            RotorState(st.quat[b : b + 1], st.omega_body[b : b + 1]),
            u[b : b + 1],
            T[b : b + 1],
            params,
            10,
        )
        assert np.max(np.abs(one.quat[0] - out.quat[b])) <= 1e-12
        assert np.max(np.abs(one.omega_body[0] - out.omega_body[b])) <= 1e-12


def test_friction_dissipates_and_torque_free_spin_is_steady(params):
    st = make_state(np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 10.0]]))
    zero_u, zero_T = np.zeros((1, 10)), np.zeros((1, 3))
    _, w_dot = derivatives(st.quat, st.omega_body, zero_u, zero_T, params)
    assert w_dot[0, 2] == pytest.approx(-params.rotor.friction * 10.0 / params.rotor.I_a)
    free = _frictionless(params)
    _, w_dot = derivatives(st.quat, st.omega_body, zero_u, zero_T, free)
    assert np.allclose(w_dot, 0.0)


def test_external_torque_is_in_the_stator_frame(params):
    """A torque about stator X on a rotor turned 90 deg about Z accelerates rotor -y."""
    st = make_state(np.array([[0.0, 0.0, math.pi / 2]]), np.zeros((1, 3)))
    _, w_dot = derivatives(
        st.quat, st.omega_body, np.zeros((1, 10)), np.array([[1e-3, 0.0, 0.0]]), params
    )
    assert np.allclose(w_dot[0], [0.0, -1e-3 / params.rotor.I_t, 0.0])


@pytest.mark.slow
def test_torque_free_conservation_1500rpm(params):
    """A frictionless, torque-free rotor at 1500 rpm, tilted 10 deg and wobbling: 10 s through
    the compiled kernel (physics.dynamics_nb.rk4_period, the env's integrator), 0.5 s through the
    numpy reference (dynamics.rk4_step, ~50x slower; 10 s of it took 4 min of the suite), and
    the two agree where they overlap."""
    from swm_gym.physics import dynamics_nb, torque_nb

    p = _frictionless(params)
    w = 1500 * math.pi / 30
    st = RotorState(
        quat_from_euler_xyz(np.array([[math.radians(10), 0.0, 0.0]])), np.array([[8.0, -5.0, w]])
    )
    E0, L0 = kinetic_energy(st, p), angular_momentum_stator(st, p)

    def drift(s):
        dE = abs(kinetic_energy(s, p)[0] / E0[0] - 1)
        dL = np.linalg.norm(angular_momentum_stator(s, p) - L0) / np.linalg.norm(L0)
        return dE, dL

    n_sub = 20  # a 50 us substep; at the default rule (4) the drift is ~6e-10 per second
    u, T = np.zeros((1, 10)), np.zeros((1, 3))
    dt = p.timing.control_period
    h = dt / n_sub
    worst_q = 0.0
    ref = st
    for k in range(500):
        if k % 50 == 0:
            # rk4_step renormalizes the quaternion, which would hide a q_dot with a radial part:
            # one RK4 substep without the renormalization keeps |q| = 1 to O((h w)^5)
            q, om = ref.quat, ref.omega_body
            k1q, k1w = derivatives(q, om, u, T, p)
            k2q, k2w = derivatives(q + 0.5 * h * k1q, om + 0.5 * h * k1w, u, T, p)
            k3q, k3w = derivatives(q + 0.5 * h * k2q, om + 0.5 * h * k2w, u, T, p)
            k4q, _ = derivatives(q + h * k3q, om + h * k3w, u, T, p)
            q1 = q + (h / 6) * (k1q + 2 * k2q + 2 * k3q + k4q)
            worst_q = max(worst_q, abs(float(np.linalg.norm(q1)) - 1.0))
        ref = rk4_step(ref, u, T, p, n_sub)
    assert max(drift(ref)) < 1e-10  # measured 3e-15 (energy), 9e-13 (momentum) after 0.5 s
    assert worst_q < 1e-11  # measured ~1e-13; a radial q_dot part would give ~h |w| = 8e-3

    kp = torque_nb.kernel_params(p)
    quat, omega = st.quat.copy(), st.omega_body.copy()
    inertia = np.array([[p.rotor.I_t, p.rotor.I_t, p.rotor.I_a]])
    friction, scale = np.zeros((1, 3)), np.ones(1)
    for k in range(10_000):
        dynamics_nb.rk4_period(quat, omega, u, T, inertia, friction, scale, kp, n_sub, dt)
        if k == 499:  # the same 0.5 s as the reference (same formulas; measured 5e-15, 2e-14)
            np.testing.assert_allclose(quat, ref.quat, rtol=0, atol=1e-12)
            np.testing.assert_allclose(omega, ref.omega_body, rtol=0, atol=1e-10)
    dE, dL = drift(RotorState(quat, omega))
    assert dE < 1e-9 and dL < 1e-9  # measured 5e-14, 8e-13 after 10 s


def test_lagrangian_agrees_with_quaternion_integration(params, rng):
    """Euler-angle Lagrangian (eq. 8, corrected) vs quaternion + Euler's equations."""
    B = 6
    q1 = rng.uniform([-0.3, -0.3, -np.pi], [0.3, 0.3, np.pi], size=(B, 3))
    q2 = rng.uniform(-5, 5, size=(B, 3))
    q2[:, 2] += 15.0
    T = rng.uniform(-2e-4, 2e-4, size=(B, 3))  # random constant stator torque
    p = params
    st = make_state(q1, q2)
    for _ in range(1000):
        st = rk4_step(st, np.zeros((B, 10)), T, p, 10)
    quat_angles = quat_to_euler_xyz(st.quat)
    for b in range(B):

        def rhs(_t, x, b=b):
            acc = lagrangian_accel(
                x[None, :3], x[None, 3:], T[b : b + 1], p.rotor.I_a, p.rotor.I_t, p.rotor.friction
            )
            return np.concatenate([x[3:], acc[0]])

        sol = solve_ivp(
            rhs, (0, 1.0), np.concatenate([q1[b], q2[b]]), method="DOP853", rtol=1e-12, atol=1e-12
        )
        lag = sol.y[:3, -1]
        assert np.max(np.abs(lag[:2] - quat_angles[b, :2])) < 1e-8
        dg = (lag[2] - quat_angles[b, 2] + np.pi) % (2 * np.pi) - np.pi
        assert abs(dg) < 1e-8
        assert np.max(np.abs(lag[:2])) < 1.2  # stayed away from the singularity


def _switching_case(params, level, dts):
    g = params.geometry
    sym = symmetry(g)
    w = level * sym.psi_min / dts
    # in steady spin, slightly behind the row-1 detent, 1 deg tilt, small wobble
    st = make_state(
        np.array([[math.radians(1.0), 0.0, row_detent_angles(g)[0] - 0.02]]),
        np.array([[0.5, -0.3, w]]),
    )
    return st, w


def _currents(params, k, level, dts):
    u, _ = spin_currents(
        np.array([k * params.timing.control_period]),
        np.array([level]),
        np.array([dts]),
        0.0,
        params.geometry,
    )
    return u


@pytest.mark.slow
@pytest.mark.parametrize(("level", "dts"), [(1, 8e-3), (1, 1e-3)])
def test_rk4_matches_solve_ivp_under_switching(params, level, dts):
    """Default substep rule vs DOP853 (rtol 1e-11), 1 s, 187.5 rpm and 1500 rpm."""
    st, w = _switching_case(params, level, dts)
    n_sub = params.timing.substeps(w)
    dt = params.timing.control_period
    x = np.concatenate([st.quat[0], st.omega_body[0]])
    worst = 0.0
    for k in range(1000):
        u = _currents(params, k, level, dts)
        st = rk4_step(st, u, np.zeros((1, 3)), params, n_sub)

        def rhs(_t, y, u=u):
            qd, wd = derivatives(y[None, :4], y[None, 4:], u, np.zeros((1, 3)), params)
            return np.concatenate([qd[0], wd[0]])

        sol = solve_ivp(rhs, (0, dt), x, method="DOP853", rtol=1e-11, atol=1e-13)
        x = sol.y[:, -1]
        a_ref = quat_to_euler_xyz(x[None, :4] / np.linalg.norm(x[:4]))[0]
        a = quat_to_euler_xyz(st.quat)[0]
        d = (a - a_ref + np.pi) % (2 * np.pi) - np.pi
        worst = max(worst, float(np.max(np.abs(d))))
    assert worst <= 1e-5
