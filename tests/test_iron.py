"""The stator's iron cores (physics.iron, physics.magnetics_iron; docs/model.md "Iron cores"):
the method of moments against magpylib-material-response's own solver, the cogging model
against the method of moments on the whole motor and against virtual work, the kernel against
the numpy reference, the iron-loss drag against its formula, and SWMPhysical-v1 itself."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from swm_gym.physics import iron
from swm_gym.physics.geometry import quat_to_matrix
from swm_gym.physics.params import default, physical_v1


@pytest.fixture(scope="module")
def solver():
    pytest.importorskip("magpylib_material_response")
    from magpylib_material_response.logging_config import disable_logging

    from swm_gym.physics.magnetics_iron import SHIPPED_MESH, CoreSolver

    disable_logging()
    return CoreSolver(SHIPPED_MESH["bore"])  # the shipped table's mesh (200 cells)


def test_factored_solver_equals_apply_demag(solver):
    """CoreSolver's one factored system gives apply_demag's polarization (the cited method,
    solved from scratch with the PM in the collection)."""
    import magpylib as magpy
    from magpylib_material_response.demag import apply_demag

    phi = math.radians(5.0)
    pm = solver.pm(phi)
    pm.susceptibility = 0.0
    cells = [c.copy() for c in solver.cells]
    for c in cells:
        c.susceptibility = solver.ia.mu_r - 1.0
    coll = magpy.Collection(pm, *cells)
    apply_demag(coll, inplace=True)
    J_ref = np.array([c.orientation.apply(c.polarization) for c in coll.children[1:]])
    J = solver.solve(solver.pm_field(phi))
    assert np.max(np.abs(J_ref)) > 0.5  # a PM 5 deg away biases the bore core to ~1 T
    np.testing.assert_allclose(J, J_ref, atol=1e-6 * np.max(np.abs(J_ref)))


def test_cogging_virtual_work_equals_direct_force(solver):
    """The torque on a PM two ways: dW/dphi of the induced magnetization's energy (the core
    re-solved at each angle) and magpylib's force on the PM from the magnetized cells; within
    10 % of the curve's peak."""
    h = math.radians(0.25)
    p = math.radians(5.0)  # near the peak (0.45 N m at 5 deg); the script checks 2-14 deg
    vw = (solver.cogging(p + h) - solver.cogging(p - h)) / (2 * h)
    direct = solver.cogging_torque_direct(p, meshing=400)
    assert vw > 0.3  # N m: a real torque, toward the core
    assert abs(direct - vw) <= 0.10 * 0.45, (direct, vw)


def _motor_energy(solver, rot):
    from swm_gym.physics.magnetics_iron import stator_cores_energy

    return stator_cores_energy(solver, rot)[0]


@pytest.mark.parametrize(
    "euler_deg", [(0.0, 0.0, 3.0), (2.0, -1.0, 17.0), (-4.0, 3.0, 40.0), (6.0, 5.0, 71.0)]
)
def test_cogging_model_against_the_whole_motor(solver, euler_deg):
    """The shipped pair model (iron.cogging_torque, the shipped fine-mesh table) against the
    method of moments on all 20 cores in the field of all 16 PMs at once (so the PMs' cross
    terms are in), its torque by virtual work (central differences of the energy under small
    rotations): within 10 % of the torque's scale, on every axis, and never the wrong sign
    where it matters."""
    p = physical_v1()
    rot = Rotation.from_euler("XYZ", euler_deg, degrees=True)
    R = rot.as_matrix()
    model = iron.cogging_torque(R[None], p)[0]
    h = 1e-3
    mom = np.zeros(3)
    for i in range(3):
        dv = np.zeros(3)
        dv[i] = h
        Wp = _motor_energy(solver, Rotation.from_rotvec(dv) * rot)
        Wm = _motor_energy(solver, Rotation.from_rotvec(-dv) * rot)
        mom[i] = -(Wp - Wm) / (2 * h)
    scale = max(np.max(np.abs(mom)), 0.05)
    assert np.max(np.abs(model - mom)) <= 0.10 * scale, (model, mom)
    # the energies agree too (up to the constant of the far field)
    W_model = iron.cogging_energy(R[None], p)[0]
    assert abs(W_model - _motor_energy(solver, rot)) < 0.1 * abs(W_model) + 0.05


def test_cogging_torque_is_minus_the_gradient_and_odd_table():
    """T_cog = -dW/dtheta for stator-frame rotations (the model's own potential), and g_cog
    is odd in c: flipping a PM's polarity does not change the cogging."""
    p = physical_v1()
    rng = np.random.default_rng(0)
    curve = p.iron.cogging_curve()
    c = rng.uniform(-1, 1, 50)
    np.testing.assert_allclose(curve.g(-c), -curve.g(c), atol=1e-12)
    for _ in range(3):
        rot = Rotation.from_rotvec(rng.normal(0, 0.3, 3))
        T = iron.cogging_torque(rot.as_matrix()[None], p)[0]
        h = 1e-6
        grad = np.zeros(3)
        for i in range(3):
            dv = np.zeros(3)
            dv[i] = h
            Wp = iron.cogging_energy((Rotation.from_rotvec(dv) * rot).as_matrix()[None], p)[0]
            Wm = iron.cogging_energy((Rotation.from_rotvec(-dv) * rot).as_matrix()[None], p)[0]
            grad[i] = (Wp - Wm) / (2 * h)
        np.testing.assert_allclose(T, -grad, atol=2e-3 * max(1.0, np.max(np.abs(T))))


def test_kernel_cogging_and_drag_equal_the_numpy_reference():
    """The compiled iron torque (the table's columns 4-7 and the el entries) against
    physics.iron's cogging and drag, at random poses and spin rates."""
    from numba import njit

    from swm_gym.physics.electrical_nb import electrical_params_array, iron_torque3
    from swm_gym.physics.torque_nb import kernel_params, torque_matrix_one

    @njit
    def run(el, St, X, table, Rs, w):
        # the kernel's order: torque_matrix_one fills the scratch r at the pose, the iron
        # torque reads it
        out = np.empty((Rs.shape[0], 3))
        r = np.empty((X.shape[0], 3 + St.shape[1]))
        K = np.empty((3, St.shape[1]))
        for b in range(Rs.shape[0]):
            torque_matrix_one(Rs[b], St, X, table, 1.0, r, K)
            out[b, 0], out[b, 1], out[b, 2] = iron_torque3(el, St, table, Rs[b], r, w[b])
        return out

    p = physical_v1()
    kp = kernel_params(p)
    assert kp.table.shape[1] == 8
    el = electrical_params_array(p)
    rng = np.random.default_rng(1)
    Rs = Rotation.from_rotvec(rng.normal(0, 0.4, (40, 3))).as_matrix()
    w = rng.uniform(-60, 60, 40)
    got = run(el, kp.stator_cols, kp.rotor_axes, kp.table, Rs, w)
    drag = np.zeros((40, 3))
    drag[:, 2] = w
    want = iron.cogging_torque(Rs, p) + np.einsum("bij,bj->bi", Rs, iron.iron_drag(drag, p))
    # the kernel's table re-interpolates the energy spline's C1 torque in s = sqrt(1 - |c|):
    # ~1e-5 of the largest torque where the second derivative jumps (a knot)
    np.testing.assert_allclose(got, want, atol=5e-5 * np.max(np.abs(want)))


def test_skin_factor_limits_and_fit():
    """The solid cylinder's eddy factor: 1 at low frequency (the classical loss), 2/x at high
    (the surface layer), and the kernel's fit within 0.8 % of the exact Bessel form."""
    x = np.array([1e-4, 0.05, 0.3, 1.0, 1.7, 3.0, 10.0, 50.0])
    exact = iron.skin_factor_exact(x)
    assert abs(exact[0] - 1) < 1e-9 and abs(exact[1] - 1) < 1e-5
    assert abs(exact[-1] * x[-1] / 2 - 1) < 0.02
    np.testing.assert_allclose(iron.skin_factor(x), exact, rtol=0.008)


def test_iron_drag_is_the_losses_formula():
    """IronLoss.drag(w) = P(w)/w with P the Steinmetz hysteresis and the per-harmonic eddy
    losses of the shipped flux waveform (recomputed here from the table's harmonics, the
    core's size and the declared material)."""
    d = iron.iron_data()
    mat = d["material"]
    g = d["geometries"]["bore"]
    m = d["magnets"]
    a = m["coil_id"] / 2
    V = math.pi * a * a * m["coil_length"]
    B = np.asarray(g["spin"]["axial_polarization_t"])
    bpk = 0.5 * (B.max() - B.min())
    loss = physical_v1().iron.loss()
    for rpm in (93.75, 187.5, 750.0, 1500.0):
        w = rpm * 2 * math.pi / 60
        P_h = (
            20
            * V
            * mat["steinmetz_eta_j_per_m3"]
            * bpk ** mat["steinmetz_beta"]
            * 4
            * w
            / (2 * math.pi)
        )
        P_e = 0.0
        mu = 4e-7 * math.pi * g["assumptions"]["mu_r"]
        for n, bn in enumerate(g["spin"]["harmonic_amplitudes_t"], start=1):
            we = n * 4 * w
            delta = math.sqrt(2 / (we * mu * mat["conductivity_s_per_m"]))
            p_cl = mat["conductivity_s_per_m"] * we**2 * bn**2 * a * a / 16
            P_e += 20 * V * p_cl * float(iron.skin_factor_exact(a / delta)[0])
        want = (P_h + P_e) / w
        got = float(loss.drag(w))
        assert abs(got - want) <= 0.01 * want, (rpm, got, want)
    # laminated cores keep the hysteresis and lose the eddy drag
    lam = iron.IronParams(geometry="bore", material="laminated").loss()
    assert lam.eddy == () and lam.T_h == loss.T_h


def test_v0_plants_have_no_iron_terms():
    """default() and physical() (SWM-v0, SWMPhysical-v0) carry no iron terms: the kernels get
    the 5-entry el and the 4-column table, so v0 runs the arithmetic it always ran."""
    from swm_gym.physics.electrical_nb import electrical_params_array
    from swm_gym.physics.params import physical
    from swm_gym.physics.torque_nb import kernel_params

    for p in (default(), physical()):
        assert not p.iron.active
        assert electrical_params_array(p).shape == (5,)
        assert kernel_params(p).table.shape[1] == 4
        R = quat_to_matrix(np.array([[1.0, 0, 0, 0]]))
        assert np.all(iron.cogging_torque(R, p) == 0)


def test_iron_options_refuse_bad_values():
    with pytest.raises(ValueError, match="iron.geometry"):
        iron.IronParams(geometry="rod")
    with pytest.raises(ValueError, match="iron.material"):
        iron.IronParams(geometry="bore", material="ferrite")
    import gymnasium as gym

    import swm_gym  # noqa: F401

    with pytest.raises(ValueError, match="coil_dynamics"):
        gym.make("SWMPhysical-v1", coil_dynamics=False)


# -- the coils' thermal model (physics.thermal) -------------------------------------------


def test_thermal_step_is_the_ode_solution():
    """thermal_step against solve_ivp of C dT/dt = R(T) i^2 - (T - T_a)/R_th, below and above
    the runaway threshold, and its steady state and time constant against the closed form."""
    from scipy.integrate import solve_ivp

    from swm_gym.physics.thermal import coil_thermal_params, thermal_step

    tp = coil_thermal_params()
    r20 = 20.85
    for i2 in (0.1, 0.5, 1.0):

        def rhs(t, T, i2=i2):
            heat = r20 * (1 + tp.alpha * (T[0] - 20)) * i2
            return [(heat - (T[0] - tp.ambient_c) / tp.resistance) / tp.capacity]

        sol = solve_ivp(rhs, (0, 300), [tp.ambient_c], rtol=1e-11, atol=1e-9, t_eval=[300.0])
        T = tp.ambient_c
        for _ in range(300):
            T = thermal_step(T, i2, r20, tp, 1.0)
        assert abs(T - sol.y[0, -1]) < 1e-6 * abs(sol.y[0, -1])
    # below runaway: steady state and time constant of the linear ODE
    i2 = 0.1
    b = (tp.alpha * r20 * i2 - 1 / tp.resistance) / tp.capacity
    a = (r20 * (1 - 20 * tp.alpha) * i2 + tp.ambient_c / tp.resistance) / tp.capacity
    T_ss, tau = -a / b, -1 / b
    T_tau = thermal_step(tp.ambient_c, i2, r20, tp, tau)
    assert abs((T_tau - tp.ambient_c) / (T_ss - tp.ambient_c) - (1 - math.exp(-1))) < 1e-12
    assert abs(thermal_step(tp.ambient_c, i2, r20, tp, 1e6) - T_ss) < 1e-9
    # at zero current it cools with R_th C
    T1 = thermal_step(100.0, 0.0, r20, tp, tp.time_constant)
    assert abs((T1 - tp.ambient_c) / (100.0 - tp.ambient_c) - math.exp(-1)) < 1e-12


def test_env_heats_its_coils_as_the_model_says_and_stops_at_the_limit():
    """SWMPhysical-v1 at Table 2's 4 A (u_sat = u_spin = 4 A): the kernel's pair temperatures
    follow physics.thermal.thermal_step on the currents the env reports (the mean of each
    period's first and last i^2) to 1e-9 K, and the episode ends with over_temperature when
    the hottest pair passes the class F limit."""
    import gymnasium as gym

    import swm_gym  # noqa: F401
    from swm_gym.envs.layout import TERMINATION_NAMES
    from swm_gym.physics.thermal import thermal_step

    env = gym.make("SWMPhysical-v1", params="physical_v1_table2", max_episode_steps=60_000)
    p4 = env.unwrapped.cfg.params
    assert p4.coils.u_spin == 4.0
    env.reset(seed=0)
    task = env.unwrapped._task
    T = task.state.coil_temp[0].copy()
    i_prev = task.state.coil_i[0].copy()
    tp = p4.thermal
    for k in range(60_000):
        _, _, term, _, info = env.step(np.zeros(2, dtype=np.float32))
        i = task.state.coil_i[0]
        T = thermal_step(T, 0.5 * (i_prev**2 + i**2), p4.electrical.resistance, tp, 1e-3)
        i_prev = i.copy()
        if k % 1000 == 0 or term:
            np.testing.assert_allclose(task.state.coil_temp[0], T, rtol=0, atol=1e-9)
            assert abs(info["coil_temperature_rise_k"] - (T.max() - tp.ambient_c)) < 1e-9
        if term:
            break
    assert term and TERMINATION_NAMES[info["termination"]] == "over_temperature"
    assert T.max() > tp.limit_c
    assert 2_000 < k < 60_000  # seconds at 16x the power, not the first step


# -- open-loop tilt stability, on the env (swm_gym.experiments.tilt_stability) -------------


def test_tilt_stability_threshold_is_the_envs():
    """The env's own open-loop motion decides the stability claims; two linear models agree
    with it. The Floquet exponents of the env's motion linearized along its orbit (central
    differences of the env's own step over whole switching cycles): at 187.5 rpm within 10 %
    of the env's rate on SWMPhysical-v0 (a decay) and 15 % on SWMPhysical-v1 (a growth), a pair
    (the symmetric stator's two tilt axes), and SWMPhysical-v0's threshold between 93.75 rpm
    (unstable) and 107 rpm (stable). The averaged model along the orbit: SWMPhysical-v0 decays
    at 107 and 187.5 rpm in the env and in the model; on SWMPhysical-v1 the cogging makes zero
    tilt unstable, the env's rate within 15 % of the model's, and from 2 deg the rotor settles
    tilted (it does not leave the workspace)."""
    from swm_gym.experiments.tilt_stability import (
        averaged_growth,
        floquet,
        open_loop,
        orbit_stiffness,
    )
    from swm_gym.physics.params import physical

    for env_id, p, tol in (
        ("SWMPhysical-v0", physical(), 0.10),
        ("SWMPhysical-v1", physical_v1(), 0.15),
    ):
        rec = open_loop(env_id, 0.0, speeds=((1, 8e-3),))[0]
        env_rate = rec["tilt_0.05deg"]["growth_rate"]
        fl = floquet(env_id, 1, 8e-3)
        lam = fl["max_tilt_exponent"]
        assert abs(lam - env_rate) <= tol * abs(env_rate), (env_id, lam, env_rate)
        assert abs(fl["tilt_exponents"][1] - lam) < 0.05 * abs(lam) + 0.05
        orb = orbit_stiffness(env_id, 1, 8e-3)
        model = averaged_growth(p, orb["k_mean"], orb["spin_rate"])
        if env_id == "SWMPhysical-v0":
            assert env_rate < -0.5 and model < 0, (rec, orb, model)
        else:
            assert env_rate > 20 and abs(env_rate - model) <= 0.15 * model, (env_rate, model)
            big = rec["tilt_2deg"]
            assert not big["terminated"] and 2.0 < big["end_tilt_deg"] < 15.0
    rec = open_loop("SWMPhysical-v0", 0.0, speeds=((1, 14e-3),))[0]
    orb = orbit_stiffness("SWMPhysical-v0", 1, 14e-3)
    model = averaged_growth(physical(), orb["k_mean"], orb["spin_rate"])
    assert rec["tilt_0.05deg"]["growth_rate"] < -0.5 and model < 0, (rec, orb, model)
    assert floquet("SWMPhysical-v0", 1, 14e-3)["max_tilt_exponent"] < -1.0
    assert floquet("SWMPhysical-v0", 1, 16e-3)["max_tilt_exponent"] > 0.2


def test_current_sensor_noise_enters_the_loop_and_the_voltage_modes_observation():
    """SWMPhysical-v1's current sensor (10 mA RMS): in the voltage mode the observed currents
    are the true ones plus that noise; in the torque mode the current loop regulates the
    measured current, so the true currents move by the noise's order against an exact
    sensor on the same episode. Without it nothing is drawn (v0's streams are unchanged:
    ../shared/tools/v0_rollouts.py)."""
    import dataclasses

    import gymnasium as gym

    import swm_gym  # noqa: F401

    p = physical_v1()
    sd = p.electrical.current_noise
    assert sd == 0.01
    env = gym.make("SWMPhysical-v1", action_mode="voltage")
    obs, _ = env.reset(seed=3)
    diffs = []
    for _ in range(300):  # zero volts: the spin runs down and the tilt falls; enough samples
        obs, _, term, _, info = env.step(np.zeros(10, dtype=np.float32))
        diffs.append(obs[-10:] - info["currents"])
        if term:
            break
    d = np.array(diffs)
    assert d.shape[0] >= 30
    assert abs(d.std() - sd) < 0.1 * sd and abs(d.mean()) < 0.2 * sd

    exact = dataclasses.replace(p, electrical=dataclasses.replace(p.electrical, current_noise=0.0))
    cur = {}
    for name, params in (("noisy", p), ("exact", exact)):
        e = gym.make("SWMPhysical-v1", params=params, disturbance=None)
        e.reset(seed=4)
        cur[name] = np.array(
            [e.step(np.zeros(2, dtype=np.float32))[4]["currents"] for _ in range(300)]
        )
    rms = float(np.sqrt(np.mean((cur["noisy"] - cur["exact"]) ** 2)))
    assert 0.2 * sd < rms < 5 * sd, rms
