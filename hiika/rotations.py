"""Rotation matrices <-> unit quaternions, and the rotation log and exp, for stacks.

The one implementation of these conversions for the project (the planner's slerp, the API's
pose fields). Quaternions are passed as their components ``(w, x, y, z)``, each (k,), never as
bare (k, 4) arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Quaternions = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


def quaternions_to_matrices(
    w: FloatArray, x: FloatArray, y: FloatArray, z: FloatArray
) -> FloatArray:
    """Rotation matrices (k, 3, 3) of unit quaternions given as components (k,) each."""
    out = np.empty((w.shape[0], 3, 3))
    out[:, 0, 0] = 1 - 2 * (y * y + z * z)
    out[:, 0, 1] = 2 * (x * y - w * z)
    out[:, 0, 2] = 2 * (x * z + w * y)
    out[:, 1, 0] = 2 * (x * y + w * z)
    out[:, 1, 1] = 1 - 2 * (x * x + z * z)
    out[:, 1, 2] = 2 * (y * z - w * x)
    out[:, 2, 0] = 2 * (x * z - w * y)
    out[:, 2, 1] = 2 * (y * z + w * x)
    out[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrices_to_quaternions(R: ArrayLike) -> Quaternions:
    """Unit quaternions ``(w, x, y, z)``, each (k,), of rotation matrices (k, 3, 3), w >= 0.

    Shepperd's method: the largest of the four squared components decides the formula, so that
    no branch divides by a small number and every angle (0 and pi included) is accurate.
    """
    M = np.asarray(R, dtype=np.float64)
    r00, r01, r02 = M[:, 0, 0], M[:, 0, 1], M[:, 0, 2]
    r10, r11, r12 = M[:, 1, 0], M[:, 1, 1], M[:, 1, 2]
    r20, r21, r22 = M[:, 2, 0], M[:, 2, 1], M[:, 2, 2]
    trace = r00 + r11 + r22
    choice = np.argmax(np.stack([r00, r11, r22, trace]), axis=0)
    # Unnormalised (x, y, z, w) for each choice; row c is used where choice == c.
    q = np.empty((4, 4, M.shape[0]))
    q[0] = [1.0 - trace + 2.0 * r00, r10 + r01, r20 + r02, r21 - r12]
    q[1] = [r01 + r10, 1.0 - trace + 2.0 * r11, r21 + r12, r02 - r20]
    q[2] = [r02 + r20, r12 + r21, 1.0 - trace + 2.0 * r22, r10 - r01]
    q[3] = [r21 - r12, r02 - r20, r10 - r01, 1.0 + trace]
    x, y, z, w = np.take_along_axis(q, choice[None, None, :], axis=0)[0]
    sign = np.where(w < 0.0, -1.0, 1.0)  # w >= 0: the angle in [0, pi]
    norm = np.sqrt(x * x + y * y + z * z + w * w) * sign
    return w / norm, x / norm, y / norm, z / norm


def rotation_log(R: ArrayLike) -> FloatArray:
    """Rotation vectors (axis times angle in [0, pi]) of rotation matrices, (k, 3, 3) -> (k, 3).

    Through the unit quaternion (:func:`matrices_to_quaternions`), then ``2 atan2(|v|, w)``
    along ``v``: to rounding the same as scipy's ``Rotation.from_matrix(R).as_rotvec()``, whose
    per-call overhead dominated on a few thousand matrices.
    """
    w, x, y, z = matrices_to_quaternions(R)
    nv = np.sqrt(x * x + y * y + z * z)
    angle = 2.0 * np.arctan2(nv, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(nv > 0.0, angle / nv, 2.0)
    return np.stack([x * scale, y * scale, z * scale], axis=-1)


def rotation_exp(rotvec: ArrayLike) -> FloatArray:
    """Rotation matrices of rotation vectors, (k, 3) -> (k, 3, 3) (scipy's
    ``Rotation.from_rotvec(v).as_matrix()`` to rounding), through the unit quaternion."""
    v = np.asarray(rotvec, dtype=np.float64)
    angle = np.sqrt(np.einsum("ij,ij->i", v, v))
    w = np.cos(0.5 * angle)
    # sin(angle / 2) / angle, exact at 0 (numpy's sinc is sin(pi x) / (pi x)).
    half = 0.5 * np.sinc(angle / (2.0 * np.pi))
    return quaternions_to_matrices(w, v[:, 0] * half, v[:, 1] * half, v[:, 2] * half)
