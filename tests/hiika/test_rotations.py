"""The rotation conversions: quaternions, matrices, log and exp agree with scipy and invert."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

import hiika


def test_matrix_quaternion_round_trip_agrees_with_scipy_with_w_non_negative() -> None:
    rng = np.random.default_rng(8)
    R = Rotation.random(2000, random_state=rng).as_matrix()
    # Half turns and the identity, where a naive formula divides by zero.
    R = np.concatenate([R, np.diag([1.0, -1.0, -1.0])[None], np.diag([-1.0, 1.0, -1.0])[None],
                        np.diag([-1.0, -1.0, 1.0])[None], np.eye(3)[None]])
    w, x, y, z = hiika.matrices_to_quaternions(R)
    assert (w >= 0).all()
    np.testing.assert_allclose(w * w + x * x + y * y + z * z, 1.0, atol=1e-15)
    np.testing.assert_allclose(hiika.quaternions_to_matrices(w, x, y, z), R, atol=1e-15)
    ref = Rotation.from_matrix(R).as_quat()  # (x, y, z, w)
    ref *= np.where(ref[:, 3:] < 0, -1.0, 1.0)
    mine = np.stack([x, y, z, w], axis=1)
    # At w = 0 the sign is a convention: compare up to sign there.
    flip = np.where(np.abs(ref[:, 3:]) < 1e-12, np.sign(np.sum(ref * mine, axis=1))[:, None], 1.0)
    np.testing.assert_allclose(mine * flip, ref, atol=1e-15)


def test_rotation_log_inverts_rotation_exp() -> None:
    rng = np.random.default_rng(9)
    axis = rng.standard_normal((1000, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    v = axis * rng.uniform(0.0, np.pi - 1e-6, (1000, 1))
    np.testing.assert_allclose(hiika.rotation_log(hiika.rotation_exp(v)), v, atol=1e-14)
