import math

import numpy as np
import pytest

from swm_gym.physics import geometry as G
from swm_gym.physics.switching import row_detent_angles, switching_rows
from swm_gym.physics.torque import (
    find_equilibrium,
    forward_torque,
    inverse_torque,
    magnetic_stiffness,
    static_deflection_over_rows,
    torque_matrix,
)
from swm_gym.physics.torque_curve import (
    calibrated_curve,
    gaussian_derivative,
    load_curve,
    load_curve_table,
    shipped_curves,
)


def _K(params, R):
    g = params.geometry
    return torque_matrix(R, g.stator_axes, g.rotor_axes, params.curve)


def _random_R(rng, n, tilt=0.35):
    a = rng.uniform([-tilt, -tilt, -np.pi], [tilt, tilt, np.pi], size=(n, 3))
    return G.euler_xyz_to_matrix(a)


def test_zero_current_zero_torque_and_linearity(params, rng):
    K = _K(params, _random_R(rng, 16))
    assert np.all(forward_torque(K, np.zeros((16, 10))) == 0)
    u1, u2 = rng.uniform(-1, 1, (2, 16, 10))
    a, b = 0.7, -1.3
    assert np.allclose(
        forward_torque(K, a * u1 + b * u2),
        a * forward_torque(K, u1) + b * forward_torque(K, u2),
        atol=1e-14,
    )


def test_cheap_form_equals_literal_eq6b(params, rng):
    """K_j = -sum_k f(phi_jk) (s_j x r_k)/|s_j x r_k| (eq. 6b, literal) vs the g(c) form."""
    g = params.geometry
    R = _random_R(rng, 8)
    r = np.einsum("bij,kj->bki", R, g.rotor_axes)
    lit = np.zeros((8, 3, g.m_s))
    for b in range(8):
        for j, s in enumerate(g.stator_axes):
            for rk in r[b]:
                cr = np.cross(s, rk)
                phi = math.acos(np.clip(s @ rk, -1, 1))
                lit[b, :, j] -= params.curve.f(np.array(phi)) * cr / np.linalg.norm(cr)
    assert np.allclose(_K(params, R), lit, atol=1e-12)


@pytest.mark.parametrize(
    "curve", [calibrated_curve(), load_curve("air_core"), load_curve("iron_core")]
)
def test_f_symmetry_and_g_finite_at_alignment(curve):
    phi = np.radians(np.linspace(0, 90, 181))
    assert np.allclose(curve.f(np.pi - phi), curve.f(phi), atol=1e-14)
    assert curve.f(np.array(0.0)) == 0.0
    c = np.array([1.0, 1 - 1e-12, 1 - 1e-6, -1.0])
    v = curve.g(c)
    assert np.all(np.isfinite(v))
    assert np.allclose(curve.g(-c), v)
    # g(c) sqrt(1 - c^2) = f(arccos c) away from alignment
    cc = np.cos(phi[1:-1])
    assert np.allclose(curve.g(cc) * np.sqrt(1 - cc**2), curve.f(phi[1:-1]), atol=1e-13)


def test_sign_convention_positive_current_pulls_pm_toward_em(params):
    """With only EM pair 1 energized positively, PM pair 1 (6 deg below it at the home pose)
    is pulled toward it: the torque turns r_1 toward s_1."""
    g = params.geometry
    s1, x1 = g.stator_axes[0], g.rotor_axes[0]
    assert math.degrees(math.acos(s1 @ x1)) == pytest.approx(6.0)  # the 6 deg rest offset
    u = np.zeros((1, 10))
    u[0, 0] = 1.0
    T = forward_torque(_K(params, np.eye(3)[None]), u)[0]
    v = np.cross(T, x1)  # velocity of r_1 under a rotation about T
    assert v @ (s1 - (s1 @ x1) * x1) > 0
    # reversing the current pushes it away
    T2 = forward_torque(_K(params, np.eye(3)[None]), -u)[0]
    assert np.allclose(T2, -T)


def test_push_pull_symmetry_pairs_6_10_vs_1_5(params):
    """At zero tilt, the minimum-norm (eq. 12b) currents for a tilt torque are opposite on
    pairs 6-10 and 1-5, and equal for a spin torque (paper, "OL Inclination")."""
    for gam in np.radians([0.0, 13.0, 30.0]):
        K = _K(params, G.rot_z(np.array([gam])))
        tilt = inverse_torque(K, np.array([[0.03, -0.02, 0.0]])).u[0]
        spin = inverse_torque(K, np.array([[0.0, 0.0, 0.05]])).u[0]
        assert np.allclose(tilt[5:], -tilt[:5], atol=1e-12)
        assert np.allclose(spin[5:], spin[:5], atol=1e-12)
    # mirror symmetry about XZ at gamma = 0: for a torque about X, u_5 = u_2 and u_4 = u_3
    # (the note under Table 6)
    K0 = _K(params, np.eye(3)[None])
    ux = inverse_torque(K0, np.array([[0.05, 0.0, 0.0]])).u[0]
    assert ux[4] == pytest.approx(ux[1], abs=1e-12) and ux[3] == pytest.approx(ux[2], abs=1e-12)
    assert abs(ux[1]) > 1e-3


def test_inverse_reproduces_reachable_and_flags_unreachable(params, rng):
    K = _K(params, _random_R(rng, 32))
    u0 = rng.uniform(-0.4, 0.4, (32, 10))
    T_d = forward_torque(K, u0)
    for method in ("clip", "bounded"):
        res = inverse_torque(K, T_d, -1.0, 1.0, method=method)
        assert np.all(res.reachable)
        assert np.max(np.abs(res.torque - T_d)) < 1e-9
        assert np.all(np.abs(res.u) <= 1.0)
    big = np.tile([[20.0, 0.0, 0.0]], (32, 1))
    for method in ("clip", "bounded"):
        res = inverse_torque(K, big, -1.0, 1.0, method=method)
        assert not np.any(res.reachable) and np.all(res.saturated)
        assert np.all(np.abs(res.u) <= 1.0 + 1e-12)
    # bounded least squares gets at least as close as clipping
    clip = inverse_torque(K, big, -1.0, 1.0, method="clip")
    bnd = inverse_torque(K, big, -1.0, 1.0, method="bounded")
    assert np.all(bnd.residual <= clip.residual + 1e-12)


def test_inverse_regularizes_singular_K():
    K = np.zeros((1, 3, 4))
    K[0, 0, 0] = 1.0
    K[0, 1, 1] = 1.0  # no authority about Z
    res = inverse_torque(K, np.array([[0.1, 0.2, 0.3]]))
    assert np.all(np.isfinite(res.u)) and np.max(np.abs(res.u)) < 1.0
    assert np.allclose(res.torque[0, :2], [0.1, 0.2], atol=1e-5)
    assert not res.reachable[0]


def test_inverse_rejects_bad_input(params):
    K = _K(params, np.eye(3)[None])
    with pytest.raises(ValueError, match="shape"):
        inverse_torque(K, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        inverse_torque(K, np.array([[np.nan, 0, 0]]))
    with pytest.raises(ValueError, match="method"):
        inverse_torque(K, np.zeros((1, 3)), method="magic")


def test_stiffness_symmetric_and_matches_torque_slope(params, rng):
    g = params.geometry
    R = _random_R(rng, 6, tilt=0.1)
    u = rng.uniform(-1, 1, (6, 10))
    S = magnetic_stiffness(R, u, g.stator_axes, g.rotor_axes, params.curve)
    raw = np.empty_like(S)
    h = 1e-6
    for j, rot in enumerate((G.rot_x, G.rot_y, G.rot_z)):
        Tp = forward_torque(_K(params, rot(np.array(h)) @ R), u)
        Tm = forward_torque(_K(params, rot(np.array(-h)) @ R), u)
        raw[:, :, j] = -(Tp - Tm) / (2 * h)
    assert np.allclose(S, raw, atol=1e-6)
    # conservative torque on the rotation group: S - S^T = [T]x (symmetric at equilibria)
    T = forward_torque(_K(params, R), u)
    skew = np.zeros((6, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -T[:, 2], T[:, 1], -T[:, 0]
    skew -= np.swapaxes(skew, 1, 2)
    assert np.allclose(S - np.swapaxes(S, 1, 2), skew, atol=1e-6)


def test_default_curve_rows_are_open_loop_stable_detents(params):
    g = params.geometry
    R0 = G.rot_z(row_detent_angles(g))
    u = switching_rows(g)
    R, S = find_equilibrium(R0, u, g.stator_axes, g.rotor_axes, params.curve)
    assert np.allclose(R, R0, atol=1e-9)  # the detent is at zero tilt and the row centre
    ev = np.linalg.eigvalsh(S)
    assert np.all(ev > 5.0)  # N m/rad, all three axes
    assert np.allclose(ev, ev[0], rtol=1e-6)  # rows are rotated copies of each other


def test_narrow_curves_make_the_detents_tilt_unstable(params):
    """DESIGN.md: a peak at 5-7 deg (the first-principles range) gives unstable detents."""
    g = params.geometry
    u = switching_rows(g)
    R0 = G.rot_z(row_detent_angles(g))
    for curve, stable in [
        (gaussian_derivative(6.0, 1.0), False),
        (load_curve("air_core"), False),
        (load_curve("iron_core"), False),
        (gaussian_derivative(9.0, 1.0), True),
    ]:
        S = magnetic_stiffness(R0, u, g.stator_axes, g.rotor_axes, curve)
        assert bool(np.all(np.linalg.eigvalsh(S) > 0)) is stable, curve.source


def test_calibration_hits_table8_open_loop_deflection(params):
    d = static_deflection_over_rows(
        params.geometry, params.curve, params.coils, np.array([0.05, 0.0, 0.0])
    )
    assert math.degrees(np.max(np.abs(d[:, 0]))) == pytest.approx(0.24, rel=1e-9)
    assert params.curve.source == "calibrated"
    phi_p, _f_p = params.curve.peak()
    assert math.degrees(phi_p) == pytest.approx(10.0, abs=0.01)


def test_shipped_curves_tables_and_fits():
    assert shipped_curves() == ["air_core", "iron_core"]
    for name, (lo, hi) in {"air_core": (4.0, 6.0), "iron_core": (5.5, 7.5)}.items():
        phi, f = load_curve_table(name)
        assert f[0] == pytest.approx(0.0, abs=1e-9)
        peak = math.degrees(phi[np.argmax(f)])
        assert lo <= peak <= hi
        assert np.max(np.abs(f[phi > math.radians(25)])) < 0.03 * f.max()
        fit = load_curve(name)
        assert np.max(np.abs(fit.f(phi) - f)) < 0.02 * f.max()


def test_magpylib_recomputation_matches_shipped_table():
    pytest.importorskip("magpylib")
    from swm_gym.physics.magnetics import pole_pair_torque

    for name in ("air_core", "iron_core"):
        phi, f = load_curve_table(name)
        idx = [0, 6, 10, 16, 40]  # 0, 3, 5, 8, 20 deg
        got = pole_pair_torque(phi[idx], name)
        assert np.allclose(got, f[idx], rtol=1e-6, atol=1e-9), name
        # and the sign is physical: positive current attracts (f > 0 near alignment)
        assert got[2] > 0


def test_redistributed_allocation_reaches_what_clipping_misses(params):
    """Holding alpha = 5 deg needs the spin currents' restoring torque cancelled with the spin
    currents at the limit: clipping the minimum-norm increments under-delivers by 0.3-0.45 N m,
    redistribution (and bounded least squares) deliver it exactly, within the bounds."""
    g = params.geometry
    rows = switching_rows(g)
    det = row_detent_angles(g)
    for k in range(10):
        for off in np.radians([-4.5, 0.0, 4.5]):
            R = G.euler_xyz_to_matrix(np.array([[math.radians(5.0), 0.0, det[k] + off]]))
            K = torque_matrix(R, g.stator_axes, g.rotor_axes, params.curve)
            us = rows[k][None]
            T_d = -forward_torque(K, us)
            T_d[:, 2] = 0.0
            lo, hi = -1 - us, 1 - us
            clip = inverse_torque(K, T_d, lo, hi, method="clip")
            red = inverse_torque(K, T_d, lo, hi, method="redistribute")
            bnd = inverse_torque(K, T_d, lo, hi, method="bounded")
            assert clip.residual[0] > 0.2
            assert red.reachable[0] and bnd.reachable[0]
            assert np.all(red.u >= lo - 1e-12) and np.all(red.u <= hi + 1e-12)
