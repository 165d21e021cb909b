"""First-principles rotor mass properties and the split friction (swm_gym.physics.mass_properties).

The analytic tensor sum is checked against a seeded Monte-Carlo integration of the same solid
(written here independently: magnets placed from eq. 1, occupancy magnet > shaft > shell).
"""

import dataclasses
import math

import numpy as np
import pytest

from swm_gym.physics import mass_properties as mp
from swm_gym.physics import rotor_friction as rf
from swm_gym.physics.params import default
from swm_gym.physics.spin import max_spin_torque
from swm_gym.physics.torque_curve import calibrated_curve, load_curve

TABLE3_IA, TABLE3_IT = 6.0576e-5, 3.8628e-5


# --------------------------------------------------------------------------- Monte Carlo


def _magnet_axes_eq1(m_r: int, phi_r: float) -> np.ndarray:
    """Both ends of every pole pair of eq. 1, written out again (no package code)."""
    out = []
    for i in range(1, m_r + 1):
        d = (i - 1) * 2 * math.pi / m_r
        x = (-1) ** (i - 1) * np.array(
            [math.cos(phi_r) * math.cos(d), math.cos(phi_r) * math.sin(d), math.sin(phi_r)]
        )
        out += [x, -x]
    return np.array(out)


def _density(b: mp.RotorBuild, p: np.ndarray) -> np.ndarray:
    """Density [kg/m^3] at points p (N, 3) of the solid described by ``b``."""
    rho = np.zeros(len(p))
    a, L, R = b.magnet_diameter / 2, b.magnet_length, b.radius
    in_magnet = np.zeros(len(p), dtype=bool)
    for e in _magnet_axes_eq1(b.m_r, b.phi_r):
        zeta = p @ e
        radial2 = np.einsum("ij,ij->i", p, p) - zeta**2
        in_magnet |= (zeta >= R - L) & (zeta <= R) & (radial2 <= a * a)
    bs = b.shaft_diameter / 2
    in_shaft = (
        ~in_magnet
        & (np.abs(p[:, 2]) <= b.shaft_length / 2)
        & (p[:, 0] ** 2 + p[:, 1] ** 2 <= bs * bs)
    )
    r = np.linalg.norm(p, axis=1)
    in_shell = ~in_magnet & ~in_shaft & (r >= R - b.shell_thickness) & (r <= R)
    rho[in_magnet] = b.magnet_density
    rho[in_shaft] = b.shaft_density
    rho[in_shell] = b.shell_density
    return rho


def _mc_box(b, lo, hi, n, rng, chunk=500_000):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    vol = float(np.prod(hi - lo))
    m, f, J = 0.0, np.zeros(3), np.zeros((3, 3))
    done = 0
    while done < n:
        k = min(chunk, n - done)
        p = lo + (hi - lo) * rng.random((k, 3))
        w = _density(b, p)
        m += w.sum()
        f += w @ p
        r2 = np.einsum("ij,ij->i", p, p)
        J += np.eye(3) * (w @ r2) - np.einsum("i,ij,ik->jk", w, p, p)
        done += k
    s = vol / n
    return m * s, f * s, J * s


def monte_carlo(b: mp.RotorBuild, n: int, seed: int = 0):
    """(mass, first moment, inertia about the centre) by Monte Carlo: a cube around the sphere
    (the magnet rims stand 0.27 mm proud of it) and two boxes around the shaft ends."""
    rng = np.random.default_rng(seed)
    h = math.hypot(b.radius, b.magnet_diameter / 2) * 1.001
    m, f, J = _mc_box(b, [-h] * 3, [h] * 3, n, rng)
    bs, zs = b.shaft_diameter / 2, b.shaft_length / 2
    if bs > 0 and zs > h:
        for sgn in (1.0, -1.0):
            z = sorted([sgn * h, sgn * zs])
            dm, df, dJ = _mc_box(b, [-bs, -bs, z[0]], [bs, bs, z[1]], n // 20, rng)
            m, f, J = m + dm, f + df, J + dJ
    return m, f, J


BUILDS = {
    "default": mp.RotorBuild(),
    # a thin aluminium shell: the magnets stand out of it inward, the pocket is a partial
    # cylinder; a thick steel shaft that cuts a larger bore
    "thin_al_shell": mp.RotorBuild(
        shell_thickness=0.005, shell_density=2700.0, shaft_diameter=0.02, shaft_length=0.2
    ),
}


@pytest.mark.parametrize("name", sorted(BUILDS))
def test_analytic_tensor_sum_matches_monte_carlo(name):
    b = BUILDS[name]
    r = mp.mass_properties(b)
    m, f, J = monte_carlo(b, 3_000_000, seed=1)
    # MC standard error here is ~0.1-0.2 %; tolerance 1 % (mass, inertia), COM within 0.3 mm
    assert r.mass == pytest.approx(m, rel=1e-2)
    assert np.linalg.norm(f / m) < 3e-4
    assert np.diag(r.inertia) == pytest.approx(np.diag(J), rel=1e-2)
    assert np.max(np.abs(J - np.diag(np.diag(J)))) < 5e-3 * np.trace(J)


def test_magnets_alone_match_monte_carlo_and_are_14x_table3():
    b = dataclasses.replace(mp.RotorBuild(), shell_density=0.0, shaft_density=0.0)
    r = mp.mass_properties(b)
    mag = r.part("magnets")
    assert r.mass == pytest.approx(mag.mass, rel=1e-12)
    m, _, J = monte_carlo(b, 3_000_000, seed=2)
    assert mag.mass == pytest.approx(m, rel=3e-2)
    assert np.diag(mag.inertia) == pytest.approx(np.diag(J), rel=3e-2)
    # 16 x 12.07 g; the "~14x Table 3" statement, exact ratios
    assert mag.mass == pytest.approx(16 * 7500 * math.pi * 0.00635**2 * 0.0127, rel=1e-12)
    it, ia = (mag.inertia[0, 0] + mag.inertia[1, 1]) / 2, mag.inertia[2, 2]
    assert it / TABLE3_IT == pytest.approx(13.73, abs=0.01)
    assert ia / TABLE3_IA == pytest.approx(13.80, abs=0.01)
    assert ia / it == pytest.approx(TABLE3_IA / TABLE3_IT, rel=1e-2)  # same shape as Table 3


def test_magnet_tensor_equals_the_direct_formula():
    """Each magnet about the centre, in its own axes: axial m a^2/2, transverse
    m (a^2/4 + L^2/12 + d^2): the rotated + shifted tensor must reproduce it."""
    b = mp.RotorBuild()
    a, L = b.magnet_diameter / 2, b.magnet_length
    m = b.magnet_density * math.pi * a * a * L
    d = b.radius - L / 2
    Ic = mp.solid_cylinder_inertia(m, a, L)
    for e in mp.magnet_axes(b):
        Q = mp.rotation_from_z(e)
        J = mp.parallel_axis(mp.rotate_inertia(Ic, Q), m, d * e)
        assert e @ J @ e == pytest.approx(m * a * a / 2, rel=1e-12)
        t = np.cross(e, [0.3, -0.5, 0.8])
        t /= np.linalg.norm(t)
        assert t @ J @ t == pytest.approx(m * (a * a / 4 + L * L / 12 + d * d), rel=1e-12)
    # the same 16 axes as eq. 1 written out (in another order)
    dist = np.linalg.norm(
        mp.magnet_axes(b)[:, None] - _magnet_axes_eq1(b.m_r, b.phi_r)[None], axis=2
    )
    assert np.all(dist.min(axis=0) < 1e-12) and np.all(dist.min(axis=1) < 1e-12)


def test_rotation_from_z_is_a_rotation_onto_the_axis():
    rng = np.random.default_rng(3)
    for e in [*rng.normal(size=(20, 3)), np.array([0, 0, -1.0]), np.array([0, 0, 2.0])]:
        Q = mp.rotation_from_z(e)
        np.testing.assert_allclose(Q @ Q.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(Q) == pytest.approx(1.0)
        np.testing.assert_allclose(Q[:, 2], e / np.linalg.norm(e), atol=1e-12)


def test_intersection_moments_reduce_to_cylinder_and_half_shell():
    a, z0, z1 = 0.01, 0.02, 0.05
    V, Mz, Szz, Srr = mp._axisym_moments(a, z0, z1, 0.0, 10.0)  # the shell contains it all
    h = z1 - z0
    assert V == pytest.approx(math.pi * a * a * h, rel=1e-12)
    assert Mz == pytest.approx(math.pi * a * a * (z1**2 - z0**2) / 2, rel=1e-12)
    assert Szz == pytest.approx(math.pi * a * a * (z1**3 - z0**3) / 3, rel=1e-12)
    assert Srr == pytest.approx(math.pi * a**4 / 2 * h, rel=1e-12)
    ri, ro = 0.03, 0.07  # a cylinder that contains the upper half of the shell
    V, Mz, Szz, Srr = mp._axisym_moments(ro, 0.0, ro, ri, ro)
    m, J = mp.spherical_shell_inertia(1.0, ri, ro)
    assert V == pytest.approx(m / 2, rel=1e-12)
    assert Szz + Srr / 2 == pytest.approx(J[0, 0] / 2, rel=1e-12)
    assert Srr == pytest.approx(J[2, 2] / 2, rel=1e-12)


def test_symmetry_com_and_triangle_inequality():
    for b in BUILDS.values():
        r = mp.mass_properties(b)
        J = r.inertia
        scale = np.trace(J)
        assert np.linalg.norm(r.com) < 1e-15
        assert np.max(np.abs(J - np.diag(np.diag(J)))) < 1e-14 * scale
        assert J[0, 0] == pytest.approx(J[1, 1], rel=1e-12)
        assert r.I_a <= 2 * r.I_t and r.I_t <= r.I_t + r.I_a  # I_a <= 2 I_t, I_t <= I_t + I_a
        p = r.principal
        assert p[2] <= p[0] + p[1] + 1e-15 * scale
        for part in r.parts:  # each part is a body too
            q = np.linalg.eigvalsh(part.inertia)
            assert q[2] <= q[0] + q[1] + 1e-15 * scale
        assert sum(part.mass for part in r.parts) == pytest.approx(r.mass)


def test_default_build_numbers():
    r = mp.mass_properties()
    assert r.mass == pytest.approx(1.343, abs=1e-3)
    assert r.I_t == pytest.approx(4.404e-3, rel=1e-3)
    assert r.I_a == pytest.approx(4.312e-3, rel=1e-3)
    assert r.part("shell").volume > 0 and r.part("shaft").mass == pytest.approx(0.0868, abs=1e-4)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"radius": 0.0}, "radius"),
        ({"radius": float("nan")}, "radius"),
        ({"shell_thickness": 0.0}, "shell_thickness"),
        ({"shell_thickness": 0.08}, "shell_thickness"),
        ({"shell_density": -1.0}, "shell_density"),
        ({"magnet_density": 0.0}, "magnet_density"),
        ({"magnet_length": 0.0762}, "magnet_length"),
        ({"magnet_diameter": -0.01}, "magnet_diameter"),
        ({"magnet_diameter": 0.05}, "magnet_diameter"),  # magnets overlap
        ({"shaft_diameter": 0.12}, "shaft_diameter"),  # cuts the magnets
        ({"shaft_length": -0.1}, "shaft_length"),
        ({"shaft_density": float("inf")}, "shaft_density"),
        ({"m_r": 7}, "m_r"),
        ({"phi_r": math.radians(95)}, "phi_r"),
    ],
)
def test_bad_builds_name_the_field(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        mp.RotorBuild(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"count": 0}, "count"),
        ({"pitch_diameter": 0.005}, "pitch_diameter"),
        ({"viscosity": -1e-6}, "viscosity"),
        ({"mu": float("nan")}, "mu"),
        ({"bore": 0.0}, "bore"),
    ],
)
def test_bad_bearings_name_the_field(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        rf.SpinBearing(**kwargs)


def test_bad_friction_inputs():
    with pytest.raises(ValueError, match="^load:"):
        rf.spin_bearing_torque(1.0, -1.0)
    with pytest.raises(ValueError, match="^rpm:"):
        rf.spin_equivalent_viscous(0.0, 10.0)
    with pytest.raises(ValueError, match="^k:"):
        rf.c_for_damping_ratio(0.1, -2.0, 1e-3)


# --------------------------------------------------------------------------- friction


def _weight():
    return mp.mass_properties().mass * mp.G_STANDARD


def test_spin_drag_is_small_at_the_operating_point_and_allows_the_fast_levels():
    W = _weight()
    rpm = np.array([187.5, 1500.0, 6000.0, 7500.0])
    w = rpm * 2 * math.pi / 60
    M = rf.spin_bearing_torque(w, W)
    assert M[0] < 3e-3  # a few mN m at most at 187.5 rpm
    assert np.all(np.diff(M) > 0)
    # at 7500 rpm: well under 1 % of the coils' spin torque capability, ~9 W
    assert M[-1] < 0.01 * max_spin_torque(default())
    assert M[-1] * w[-1] < 20.0
    # the load term is the SKF simplified M = 0.5 mu F d
    b = rf.SpinBearing()
    M_dry = rf.spin_bearing_torque(w, W, dataclasses.replace(b, f0=0.0))
    np.testing.assert_allclose(M_dry, 0.5 * b.mu * W * b.bore)


def test_published_spin_constants_match_the_functions():
    W = _weight()
    assert rf.spin_equivalent_viscous(187.5, W) == pytest.approx(rf.C_SPIN_AT_187_5_RPM, rel=0.02)
    tc, cv, err = rf.spin_drag_fit(W)
    assert tc == pytest.approx(rf.SPIN_COULOMB, rel=0.02)
    assert cv == pytest.approx(rf.SPIN_VISCOUS, rel=0.02)
    assert err < 0.25


def test_c_tilt_gives_the_stated_damping_ratios():
    I_t = mp.mass_properties().I_t
    cal = rf.row_stiffness(calibrated_curve())
    np.testing.assert_allclose(cal.tilt[0], [11.94, 36.26], atol=0.01)
    assert cal.spin[0] == pytest.approx(23.39, abs=0.01)
    iron = rf.row_stiffness(load_curve("iron_core"))
    stable = [*cal.tilt[0], *(k for k in iron.tilt[0] if k > 0)]
    z = rf.damping_ratio(rf.C_TILT, np.array(stable), I_t)
    assert np.all((z >= 0.05) & (z <= 0.2)), z
    assert rf.c_for_damping_ratio(0.1, 10.0, I_t) == pytest.approx(0.2 * math.sqrt(10 * I_t))
    assert np.isnan(rf.damping_ratio(0.05, -1.0, I_t))


def test_iron_core_detents_are_unstable_and_split():
    iron = rf.row_stiffness(load_curve("iron_core"))
    assert np.all(np.abs(iron.torque) < 1e-10)
    np.testing.assert_allclose(iron.tilt[0], [-9.12, 7.11], atol=0.01)
    assert iron.spin[0] == pytest.approx(-2.08, abs=0.01)
    split = rf.row_stiffness(load_curve("iron_core"), gamma_offset=math.radians(3.8))
    assert np.all(split.spin > 0) and np.all(split.tilt[:, 0] < 0)
    assert np.all(np.abs(split.torque) < 1e-10)
    tilted = rf.row_stiffness(calibrated_curve(), tilt=math.radians(5.0))
    assert np.all(tilted.eigenvalues > 0)
    np.testing.assert_allclose(np.degrees(np.arccos(tilted.R[:, 2, 2])), 5.0)


def test_gyroscopic_modes_and_eddy_estimate():
    (f1, z1), (f2, z2) = rf.gyroscopic_tilt_modes(20.0, 4e-3, 4e-3, 0.0, 0.05)
    assert f1 == pytest.approx(f2) and z1 == pytest.approx(z2)
    assert z1 == pytest.approx(0.05 / (2 * math.sqrt(20 * 4e-3)))
    (f1, _), (f2, _) = rf.gyroscopic_tilt_modes(20.0, 4e-3, 4e-3, 600.0, 0.05)
    assert f1 > 50 and f2 < 2  # nutation and precession split
    ct, cs = rf.thin_sheet_eddy_damping(2.5e7, 1e-3, rf.EDDY_B2_AREA[5.0])
    assert cs > ct > 0  # the same conductor damps spin more than tilt


def test_eddy_field_integral_recomputes_with_magpylib():
    magpy = pytest.importorskip("magpylib")
    m = magpy.magnet.Cylinder(
        polarization=(0, 0, 1.35), dimension=(0.0127, 0.0127), position=(0, 0, -0.00635)
    )
    x = np.linspace(-0.06, 0.06, 241)
    X, Y = np.meshgrid(x, x)
    P = np.stack([X.ravel(), Y.ravel(), np.full(X.size, 5e-3)], 1)
    B = m.getB(P)
    assert np.sum(B[:, 2] ** 2) * (x[1] - x[0]) ** 2 == pytest.approx(
        rf.EDDY_B2_AREA[5.0], rel=1e-3
    )
