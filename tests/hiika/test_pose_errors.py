"""``hiika.pose_errors``, the measuring stick of the IK tests, against hand-made cases and scipy.

Position error: |p_a - p_b| [m]. Orientation error: the angle of R_a^T R_b [rad], i.e. the
magnitude of the rotation vector of the relative rotation, in [0, pi].
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import hiika


def rot(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation about a unit axis by an angle (Rodrigues, written out), (3, 3)."""
    x, y, z = axis / np.linalg.norm(axis)
    c, s, C = np.cos(angle), np.sin(angle), 1.0 - np.cos(angle)
    return np.array([
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ])


def pose(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


A = pose(rot(np.array([0.3, -0.5, 0.8]), 0.9), [0.2, -0.4, 0.7])  # an arbitrary reference pose


def test_a_pure_translation_of_known_length():
    # (3, 4, 12) has length 13 exactly; scaled to 13 mm.
    B = A.copy()
    B[:3, 3] += 1e-3 * np.array([3.0, 4.0, 12.0])
    dp, dr = hiika.pose_errors(A, B)
    assert dp == pytest.approx(13e-3, rel=1e-15)
    assert dr == 0.0
    dp, dr = hiika.pose_errors(B, A)  # symmetric
    assert dp == pytest.approx(13e-3, rel=1e-15) and dr == 0.0
    dp, dr = hiika.pose_errors(A, A)
    assert dp == 0.0 and dr == 0.0


@pytest.mark.parametrize("angle", [0.1, 0.5, 1.0, 2.0, 3.0])
@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, -2, 2]])
def test_a_rotation_of_known_angle_about_a_known_axis(axis, angle):
    R = rot(np.array(axis, dtype=float), angle)
    B = A @ pose(R, [0, 0, 0])  # turned in its own frame: R_a^T R_b = R
    dp, dr = hiika.pose_errors(A, B)
    assert dr == pytest.approx(angle, abs=2e-15)
    assert dp == 0.0
    C = pose(R, [0, 0, 0]) @ A  # turned in the world frame: the same angle (conjugate)
    assert hiika.pose_errors(A, C)[1] == pytest.approx(angle, abs=2e-15)
    assert hiika.pose_errors(C, A)[1] == pytest.approx(angle, abs=2e-15)


@pytest.mark.parametrize("angle", [1e-15, 1e-12, 1e-10, 1e-9, 3e-9, 1e-7, 1e-5])
def test_small_angles_are_measured_to_full_relative_precision(angle):
    # Where the promise lives (1e-9 rad): an arccos of the trace would return 0 or 1.5e-8 here.
    B = pose(rot(np.array([2.0, 1.0, -2.0]), angle), [0, 0, 0])
    dr = hiika.pose_errors(np.eye(4), B)[1]
    assert dr == pytest.approx(angle, rel=1e-6)


@pytest.mark.parametrize("delta", [0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_angles_near_pi(delta):
    angle = np.pi - delta
    B = pose(rot(np.array([0.0, 0.6, 0.8]), angle), [0, 0, 0])
    dr = hiika.pose_errors(np.eye(4), B)[1]
    assert dr == pytest.approx(angle, abs=1e-15)
    assert dr <= np.pi


def test_a_composed_motion():
    # B = A moved by D = (R, t) in A's frame: position error |R_a t| = |t|, angle of R.
    R = rot(np.array([1.0, 1.0, 0.0]), 0.25) @ rot(np.array([0.0, 0.0, 1.0]), -0.4)
    t = np.array([0.01, -0.02, 0.02])  # |t| = 0.03
    B = A @ pose(R, t)
    dp, dr = hiika.pose_errors(A, B)
    assert dp == pytest.approx(0.03, rel=1e-14)
    # The angle of R from its trace, by hand: cos(angle) = (tr R - 1) / 2.
    assert dr == pytest.approx(np.arccos((np.trace(R) - 1) / 2), rel=1e-12)


def test_batches_broadcast_and_agree_with_single_calls():
    rng = np.random.default_rng(3)
    Rs = Rotation.random(12, random_state=4).as_matrix()
    Ts = np.stack([pose(R, rng.uniform(-1, 1, 3)) for R in Rs]).reshape(3, 4, 4, 4)
    dp, dr = hiika.pose_errors(Ts, A)
    assert dp.shape == dr.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            one = hiika.pose_errors(Ts[i, j], A)
            assert one[0] == dp[i, j] and one[1] == dr[i, j]


def test_orientation_error_is_the_rotation_vector_magnitude_of_scipy():
    # Relative rotations of every size, 0 to pi, composed onto random poses.
    rng = np.random.default_rng(11)
    n = 2000
    Ra = Rotation.random(n, random_state=12)
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.concatenate([rng.uniform(0, np.pi, n - 400), 10.0 ** rng.uniform(-12, -2, 200),
                             np.pi - 10.0 ** rng.uniform(-9, -2, 200)])
    Rd = Rotation.from_rotvec(axes * angles[:, None])
    Ta = np.tile(np.eye(4), (n, 1, 1))
    Tb = np.tile(np.eye(4), (n, 1, 1))
    Ta[:, :3, :3] = Ra.as_matrix()
    Tb[:, :3, :3] = (Ra * Rd).as_matrix()
    Ta[:, :3, 3] = rng.uniform(-1, 1, (n, 3))
    Tb[:, :3, 3] = Ta[:, :3, 3] + rng.uniform(-1e-3, 1e-3, (n, 3))
    dp, dr = hiika.pose_errors(Ta, Tb)
    ref = np.linalg.norm((Ra.inv() * Rotation.from_matrix(Tb[:, :3, :3])).as_rotvec(), axis=1)
    np.testing.assert_allclose(dr, ref, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(dr, angles, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(dp, np.linalg.norm(Ta[:, :3, 3] - Tb[:, :3, 3], axis=1), rtol=1e-15)
