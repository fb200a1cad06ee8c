import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinematics import euler


def test_the_zxy_decomposition_matches_scipy_on_random_rotations():
    rotations = Rotation.random(5000, random_state=7)
    gamma, alpha, beta, singular = euler.decompose_zxy(rotations.as_matrix())
    # Upper-case sequences are intrinsic in scipy: "ZXY" is Rz @ Rx @ Ry.
    expected = rotations.as_euler("ZXY")
    assert not singular.any()
    np.testing.assert_allclose(gamma, expected[:, 0], atol=1e-10)
    np.testing.assert_allclose(alpha, expected[:, 1], atol=1e-10)
    np.testing.assert_allclose(beta, expected[:, 2], atol=1e-10)


def test_composing_the_decomposed_angles_gives_back_the_matrix():
    matrices = Rotation.random(1000, random_state=3).as_matrix()
    rebuilt = euler.compose_zxy(*euler.decompose_zxy(matrices)[:3])
    np.testing.assert_allclose(rebuilt, matrices, atol=1e-12)


def test_the_axis_rotations_agree_with_scipy():
    angle = 0.7
    for axis, fn in zip("xyz", (euler.rot_x, euler.rot_y, euler.rot_z), strict=True):
        np.testing.assert_allclose(
            fn(angle), Rotation.from_euler(axis, angle).as_matrix(), atol=1e-15
        )


@pytest.mark.parametrize("alpha", [np.pi / 2, -np.pi / 2])
def test_it_flags_the_singularity_and_gives_the_whole_turn_to_flexion(alpha):
    matrix = euler.compose_zxy(0.3, alpha, 0.2)
    gamma, a, beta, singular = euler.decompose_zxy(matrix)
    assert singular
    assert beta == 0.0
    assert a == pytest.approx(alpha)
    # At the singularity Rz(g) Rx(±90°) Ry(b) depends on g ± b only.
    assert gamma == pytest.approx(0.3 + 0.2 if alpha > 0 else 0.3 - 0.2)
    np.testing.assert_allclose(euler.compose_zxy(gamma, a, beta), matrix, atol=1e-12)


def test_nan_rotations_give_nan_angles():
    matrix = np.full((2, 3, 3), np.nan)
    gamma, alpha, beta, singular = euler.decompose_zxy(matrix)
    assert np.isnan(gamma).all() and np.isnan(alpha).all() and np.isnan(beta).all()
    assert not singular.any()
