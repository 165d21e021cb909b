import math

import numpy as np
import pytest

from swm_gym.physics.lagrangian import (
    body_rate_jacobian,
    coriolis,
    generalized_force,
    linearize,
    mass_matrix,
    state_form_f,
)
from swm_gym.physics.paper_numbers import eigenvalues, paper_numbers

IA, IT = 6.0576e-5, 3.8628e-5


def test_pd_eigenvalues_match_paper():
    ev = np.array(eigenvalues()["pd"])
    got = sorted((round(re, 2), round(abs(im), 2)) for re, im in ev)
    want = [
        (-0.98, 31.52),
        (-0.98, 31.52),
        (-0.5, 4.77),
        (-0.5, 4.77),
        (-0.02, 0.73),
        (-0.02, 0.73),
    ]
    assert got == sorted(want)


def test_observer_eigenvalues_match_paper():
    ev = np.array(eigenvalues()["observer"]) / 100
    got = sorted((round(re, 2), round(abs(im), 2)) for re, im in ev)
    want = [(-1.34, 0.49), (-1.34, 0.49), (-3.66, 0.18), (-3.66, 0.18), (-3.62, 0.0), (-1.38, 0.0)]
    assert got == sorted(want)


def test_paper_numbers_bundle():
    d = paper_numbers()
    assert set(d) == {"symmetry", "table1", "table4", "table5", "eigenvalues"}
    assert d["symmetry"]["psi_min_deg"] == pytest.approx(9.0)
    assert len(d["table4"]) == 5 and len(d["eigenvalues"]["pd"]) == 6


def test_mass_matrix_is_Jt_I_J_and_positive_definite(rng):
    q1 = rng.uniform(-0.35, 0.35, size=(50, 3))
    J = body_rate_jacobian(q1)
    I = np.diag([IT, IT, IA])
    assert np.allclose(mass_matrix(q1, IA, IT), np.swapaxes(J, 1, 2) @ I @ J, rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(mass_matrix(q1, IA, IT)) > 0)
    # the paper's typo: M13 is I_a sin(beta) (printed -I_t sin(beta))
    assert np.allclose(mass_matrix(q1, IA, IT)[:, 0, 2], IA * np.sin(q1[:, 1]))


def test_coriolis_from_energy_derivatives(rng):
    """C = M_dot q2 - 1/2 d(q2^T M q2)/dq1, by finite differences of M."""
    q1 = rng.uniform(-0.3, 0.3, size=(10, 3))
    q2 = rng.uniform(-20, 20, size=(10, 3))
    h = 1e-7
    C_num = np.zeros((10, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        dM = (mass_matrix(q1 + e, IA, IT) - mass_matrix(q1 - e, IA, IT)) / (2 * h)
        C_num += np.einsum("bjk,bk->bj", dM, q2) * q2[:, i : i + 1]
        C_num[:, i] -= 0.5 * np.einsum("bj,bjk,bk->b", q2, dM, q2)
    assert np.allclose(coriolis(q1, q2, IA, IT), C_num, rtol=1e-6, atol=1e-12)


def test_generalized_force_is_power_consistent(rng):
    """Q . q1_dot = T_stator . omega_stator for any rates."""
    from swm_gym.physics.geometry import euler_xyz_to_matrix

    q1 = rng.uniform(-0.3, 0.3, size=(20, 3))
    q2 = rng.normal(size=(20, 3))
    T = rng.normal(size=(20, 3))
    w_stator = np.einsum("bij,bjk,bk->bi", euler_xyz_to_matrix(q1), body_rate_jacobian(q1), q2)
    assert np.allclose(np.sum(generalized_force(q1, T) * q2, 1), np.sum(T * w_stator, 1))


def test_linearization_matches_central_differences():
    x_d = np.array([[math.radians(5), 0.02, 0.3, 0.4, -0.2, 19.635]])
    A = linearize(x_d, IA, IT)[0]
    h = 1e-6
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        col = (state_form_f(x_d + e, IA, IT) - state_form_f(x_d - e, IA, IT))[0] / (2 * h)
        assert np.allclose(A[3:, i], col, rtol=1e-6, atol=1e-8)
    assert np.array_equal(A[:3, 3:], np.eye(3)) and not A[:3, :3].any()


def test_linearization_only_depends_on_inertia_ratio():
    e1 = np.array(eigenvalues()["pd"])
    import dataclasses

    from swm_gym.physics import params as P

    p = P.default()
    p2 = dataclasses.replace(p, rotor=dataclasses.replace(p.rotor, I_a=14 * IA, I_t=14 * IT))
    assert np.allclose(np.array(eigenvalues(p2)["pd"]), e1, atol=1e-9)
