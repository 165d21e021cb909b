import numpy as np
import pytest

from swm_gym.physics import geometry as G


def _random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_quat_matrix_round_trip(rng):
    q = _random_quats(rng, 200)
    R = G.quat_to_matrix(q)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    q2 = G.matrix_to_quat(R)
    assert np.allclose(np.abs(np.sum(q * q2, axis=1)), 1.0, atol=1e-12)  # same up to sign


def test_euler_xyz_definition_and_round_trip(rng):
    a = rng.uniform([-1.5, -1.4, -3.1], [1.5, 1.4, 3.1], size=(200, 3))
    R = G.euler_xyz_to_matrix(a)
    expected = G.rot_x(a[:, 0]) @ G.rot_y(a[:, 1]) @ G.rot_z(a[:, 2])
    assert np.allclose(R, expected)
    assert np.allclose(G.matrix_to_euler_xyz(R), a, atol=1e-10)
    assert np.allclose(G.quat_to_matrix(G.quat_from_euler_xyz(a)), R, atol=1e-12)
    assert np.allclose(G.quat_to_euler_xyz(G.quat_from_euler_xyz(a)), a, atol=1e-10)


def test_rotation_sense():
    # Rx(+90 deg) takes Y to Z (right-handed)
    assert np.allclose(G.rot_x(np.array(np.pi / 2)) @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(G.rot_z(np.array(np.pi / 2)) @ [1, 0, 0], [0, 1, 0])


def test_euler_xyz_gimbal_lock_is_handled():
    a = np.array([[0.3, np.pi / 2, 0.2]])
    R = G.euler_xyz_to_matrix(a)
    b = G.matrix_to_euler_xyz(R)
    assert np.all(np.isfinite(b))
    assert b[0, 2] == 0.0
    assert np.allclose(G.euler_xyz_to_matrix(b), R, atol=1e-9)


def test_zyz_round_trip_and_shaft_meaning(rng):
    a = rng.uniform([-3.0, 0.05, -3.0], [3.0, 3.0, 3.0], size=(200, 3))
    R = G.euler_zyz_to_matrix(a)
    assert np.allclose(G.matrix_to_euler_zyz(R), a, atol=1e-10)
    shaft = R[:, :, 2]
    assert np.allclose(np.arccos(shaft[:, 2]), a[:, 1])  # beta_bar = inclination from Z
    assert np.allclose(np.arctan2(shaft[:, 1], shaft[:, 0]), a[:, 0])  # alpha_bar = azimuth


@pytest.mark.parametrize("beta_bar", [0.0, np.pi])
def test_zyz_singularity_is_handled(beta_bar):
    a = np.array([[0.7, beta_bar, -0.4]])
    R = G.euler_zyz_to_matrix(a)
    b = G.matrix_to_euler_zyz(R)
    assert np.all(np.isfinite(b)) and b[0, 0] == 0.0
    assert np.allclose(G.euler_zyz_to_matrix(b), R, atol=1e-12)


def test_xyz_zyz_conversions_agree(rng):
    a = rng.uniform(-0.35, 0.35, size=(100, 3))
    z = G.xyz_to_zyz(a)
    assert np.allclose(G.zyz_to_xyz(z), a, atol=1e-10)
    # tilt from Z equals beta_bar: cos(beta_bar) = cos(alpha) cos(beta)
    assert np.allclose(np.cos(z[:, 1]), np.cos(a[:, 0]) * np.cos(a[:, 1]))


def test_batch_shapes():
    q = np.tile([1.0, 0, 0, 0], (2, 5, 1))
    assert G.quat_to_matrix(q).shape == (2, 5, 3, 3)
    assert G.matrix_to_euler_xyz(G.quat_to_matrix(q)).shape == (2, 5, 3)
