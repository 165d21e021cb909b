"""Coil electrical dynamics (physics.electrical, physics.coil, the compiled integrator):
analytic RL responses, the energy balance, the back-EMF's sign, kernel = numpy reference."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from swm_gym.physics import electrical as E
from swm_gym.physics.coil import MU0, coil_rl, filament_inductance, wheeler
from swm_gym.physics.dynamics import make_state
from swm_gym.physics.electrical_nb import electrical_params_array, rk4_period_electrical
from swm_gym.physics.params import ElectricalParams, default
from swm_gym.physics.switching import switching_rows
from swm_gym.physics.torque_nb import kernel_params


def test_filament_inductance_converges_and_is_near_wheeler():
    """The air-core L of the filament sum: converged in the grid (0.5 %), within Wheeler's
    multilayer approximation's error (it is ~1 % only for balanced proportions: 4.9 % here)."""
    c = coil_rl(mu_app=1.0)
    dims = (1050, 0.01905, 0.00635, 0.01905)
    fine = filament_inductance(*dims, c.wire_diameter / 2, grid=(36, 100))
    assert c.inductance == pytest.approx(fine, rel=0.005)
    assert c.inductance == pytest.approx(wheeler(*dims), rel=0.06)
    # a single thin loop: the self term alone, mu0 r (ln(8 r/a) - 7/4)
    one = filament_inductance(1, 0.0201, 0.0199, 1e-4, 1e-4, grid=(1, 1))
    assert one == pytest.approx(MU0 * 0.01 * (math.log(8 * 0.01 / 1e-4) - 1.75), rel=1e-12)


def test_coil_numbers_and_defaults():
    c = coil_rl()
    ep = default().electrical
    # the shipped defaults are the coil model's values
    assert ep.resistance == pytest.approx(c.pair_resistance, rel=1e-12)
    assert ep.inductance == pytest.approx(c.pair_inductance, rel=1e-12)
    assert ep.resistance == pytest.approx(20.85, abs=0.01)
    assert 0.25e-3 < c.wire_diameter < 0.35e-3  # AWG 28-30 for 1050 turns in this winding
    for bad in ({"turns": 0}, {"inner_diameter": 0.03}, {"fill_factor": 1.5}, {"mu_app": 0.5}):
        with pytest.raises(ValueError, match="coil"):
            coil_rl(**bad)
    with pytest.raises(ValueError, match="supply_voltage"):
        ElectricalParams(supply_voltage=-1.0)


def _no_magnets(**el):
    p = default()
    return dataclasses.replace(
        p, curve=p.curve.scaled(0.0), electrical=dataclasses.replace(p.electrical, **el)
    )


def _rest(B, m):
    st = make_state(np.zeros((B, 3)), np.zeros((B, 3)))
    return E.ElectricalState(st.quat, st.omega_body, np.zeros((B, m)), np.zeros((B, m)))


@pytest.mark.parametrize("engine", ["numpy", "kernel"])
def test_voltage_step_is_the_analytic_rl_response(engine):
    """No magnets (no torque, no back-EMF): V = 10 V from i = 0 gives
    i(t) = V/R (1 - exp(-R t / L))."""
    p = _no_magnets()
    ep = p.electrical
    m = p.geometry.m_s
    s = _rest(1, m)
    V = np.full((1, m), 10.0)
    V[0, 1] = -5.0
    n_sub, dt = 40, 1e-3
    errs = []
    for k in range(1, 11):
        s = _advance(engine, s, V, p, n_sub, dt, voltage_mode=True)
        t = k * dt
        exact = V[0] / ep.resistance * (1 - math.exp(-ep.resistance * t / ep.inductance))
        errs.append(np.max(np.abs(s.current[0] - exact)) / np.max(np.abs(exact)))
    assert max(errs) < 1e-9


@pytest.mark.parametrize("engine", ["numpy", "kernel"])
def test_current_loop_is_first_order_and_saturates_at_the_supply(engine):
    """Unsaturated: the pole-zero cancelling PI gives i = i_ref (1 - exp(-w_c t)). A large
    step saturates at the supply: i = V_s/R (1 - exp(-R t/L)) until the loop takes over."""
    p = _no_magnets()
    ep = p.electrical
    m = p.geometry.m_s
    n_sub, dt = 40, 2e-4
    s = _rest(1, m)
    ref = np.full((1, m), 0.01)
    for k in range(1, 11):
        s = _advance(engine, s, ref, p, n_sub, dt)
        exact = 0.01 * (1 - math.exp(-ep.omega_c * k * dt))
        assert np.max(np.abs(s.current - exact)) < 1e-9 * 0.01
    s = _rest(1, m)
    big = np.full((1, m), 1.0)
    s = _advance(engine, s, big, p, n_sub, dt)  # 0.2 ms: V_cmd = L w_c (1 - i) > V_s
    exact = ep.supply_voltage / ep.resistance * (1 - math.exp(-ep.resistance * dt / ep.inductance))
    assert np.max(np.abs(s.current - exact)) < 1e-9
    for _ in range(100):  # 20 ms later the loop holds the reference
        s = _advance(engine, s, big, p, n_sub, dt)
    assert np.max(np.abs(s.current - 1.0)) < 1e-4


def _advance(engine, s, cmd, p, n_sub, dt, voltage_mode=False, T_ext=None):
    B = s.quat.shape[0]
    T_ext = np.zeros((B, 3)) if T_ext is None else T_ext
    if engine == "numpy":
        return E.rk4_step(s, cmd, T_ext, p, n_sub, dt, voltage_mode)[0]
    q, w, i, z = (np.array(x, copy=True) for x in s)
    rk4_period_electrical(
        q,
        w,
        i,
        z,
        np.ascontiguousarray(cmd, dtype=float),
        T_ext,
        np.tile(p.rotor.inertia, (B, 1)),
        np.tile(p.rotor.friction_axes, (B, 1)),
        np.ones(B),
        kernel_params(p),
        electrical_params_array(p, voltage_mode),
        n_sub,
        dt,
    )
    return E.ElectricalState(q, w, i, z)


def _spinning(B, rng, m):
    ang = np.column_stack([rng.uniform(-0.05, 0.05, (B, 2)), rng.uniform(-np.pi, np.pi, B)])
    rates = np.column_stack([rng.normal(0, 0.5, (B, 2)), np.full(B, 19.6)])
    st = make_state(ang, rates)
    i0 = rng.uniform(-1, 1, (B, m))
    return E.ElectricalState(st.quat, st.omega_body, i0, 20.0 * i0)


def test_energy_balance_with_resistance_inductance_and_back_emf():
    """Along 24 ms of a spinning rotor under a switching current loop, supply limit and an
    external torque: electrical input = copper loss + change of field energy 1/2 L i^2 +
    change of kinetic energy + friction loss - external work, to 1e-6 of the input."""
    rng = np.random.default_rng(3)
    p = default()
    ep = p.electrical
    m = p.geometry.m_s
    B = 4
    s0 = _spinning(B, rng, m)
    T_ext = np.tile([0.05, -0.02, 0.01], (B, 1))
    rows = switching_rows(p.geometry)
    s = s0
    energy = np.zeros((B, 4))
    for k in range(24):
        ref = np.tile(rows[(k // 8) % len(rows)], (B, 1)) * (1 + 0.3 * np.sin(k))
        s, e = E.rk4_step(s, ref, T_ext, p, 32, 1e-3)
        energy += e
    e_in, e_cu, e_fr, e_ext = energy.T
    field = 0.5 * ep.inductance * (np.sum(s.current**2, 1) - np.sum(s0.current**2, 1))
    I = p.rotor.inertia
    ke = 0.5 * (np.sum(I * s.omega_body**2, 1) - np.sum(I * s0.omega_body**2, 1))
    balance = e_cu + field + ke + e_fr - e_ext
    assert np.all(np.abs(e_in) > 1.0)  # watts over milliseconds: a real test
    assert np.max(np.abs(e_in - balance) / np.abs(e_in)) <= 1e-6
    # the mechanical part is not negligible: the back-EMF carries power
    assert np.max(np.abs(ke + e_fr - e_ext)) > 1e-3 * np.max(np.abs(e_in))


def test_back_emf_brakes_a_shorted_spinning_rotor():
    """Coils shorted (V = 0): the spinning PMs induce currents whose torque brakes the rotor;
    the kinetic energy lost beyond friction is the copper loss (+ field energy)."""
    rng = np.random.default_rng(4)
    p = default()
    m = p.geometry.m_s
    s0 = _spinning(2, rng, m)
    s0 = s0._replace(current=np.zeros((2, m)), integrator=np.zeros((2, m)))
    s, energy = s0, np.zeros((2, 4))
    for _ in range(20):
        s, e = E.rk4_step(s, np.zeros((2, m)), np.zeros((2, 3)), p, 32, 1e-3, voltage_mode=True)
        energy += e
    I = p.rotor.inertia
    ke_loss = 0.5 * (np.sum(I * s0.omega_body**2, 1) - np.sum(I * s.omega_body**2, 1))
    field = 0.5 * p.electrical.inductance * np.sum(s.current**2, 1)
    assert np.all(energy[:, 1] > 1e-4)  # induced currents dissipate
    assert np.all(ke_loss > energy[:, 2])  # more loss than friction alone
    np.testing.assert_allclose(ke_loss - energy[:, 2], energy[:, 1] + field, rtol=1e-6)
    # the same rotor with open coils (no current path) loses only friction: compare spin
    q = s.omega_body[:, 2]
    assert np.all(q < s0.omega_body[:, 2])


@pytest.mark.parametrize("voltage_mode", [False, True])
def test_kernel_equals_numpy_reference(voltage_mode):
    rng = np.random.default_rng(5)
    p = default()
    m = p.geometry.m_s
    B = 6
    s = _spinning(B, rng, m)
    cmd = rng.uniform(-1, 1, (B, m)) * (40.0 if voltage_mode else 1.0)
    T_ext = rng.normal(0, 0.05, (B, 3))
    a = E.rk4_step(s, cmd, T_ext, p, 8, 1e-3, voltage_mode)[0]
    b = _advance("kernel", s, cmd, p, 8, 1e-3, voltage_mode, T_ext)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-10)
