"""Conversions at the API edge: named-field poses <-> 4x4 matrices, quaternions (w, x, y, z)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.path import quaternions_to_matrices

from .schemas import Pose

FloatArray = NDArray[np.float64]


def poses_to_matrices(poses: Sequence[Pose]) -> FloatArray:
    """Stack request poses as ``T_world_tool`` matrices, shape (n, 4, 4) [m].

    The quaternion is within 1e-3 of unit norm (the schema checks it); the small remainder is
    divided out so that the rotation block is orthonormal to machine precision.
    """
    n = len(poses)
    p = np.array([[s.position.x, s.position.y, s.position.z] for s in poses], dtype=np.float64)
    q = np.array(
        [[s.orientation.w, s.orientation.x, s.orientation.y, s.orientation.z] for s in poses],
        dtype=np.float64,
    )
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = quaternions_to_matrices(w, x, y, z)
    T[:, :3, 3] = p
    T[:, 3, 3] = 1.0
    return T


def matrices_to_quaternions(R: FloatArray) -> FloatArray:
    """Unit quaternions (w, x, y, z) of rotation matrices (n, 3, 3), shape (n, 4), with w >= 0.

    Picks, per matrix, the largest of the four candidate divisors (Shepperd's method), so that
    no branch divides by a small number.
    """
    m = np.asarray(R, dtype=np.float64)
    tr = np.trace(m, axis1=1, axis2=2)
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((m.shape[0], 4))
    for case in range(4):
        sel = k == case
        if not sel.any():
            continue
        a = m[sel]
        if case == 0:
            s = 2.0 * np.sqrt(1.0 + tr[sel])
            q[sel] = np.stack(
                [0.25 * s, (a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s,
                 (a[:, 1, 0] - a[:, 0, 1]) / s], axis=1)  # fmt: skip
        elif case == 1:
            s = 2.0 * np.sqrt(np.maximum(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2], 1e-300))
            q[sel] = np.stack(
                [(a[:, 2, 1] - a[:, 1, 2]) / s, 0.25 * s, (a[:, 0, 1] + a[:, 1, 0]) / s,
                 (a[:, 0, 2] + a[:, 2, 0]) / s], axis=1)  # fmt: skip
        elif case == 2:
            s = 2.0 * np.sqrt(np.maximum(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2], 1e-300))
            q[sel] = np.stack(
                [(a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 0, 1] + a[:, 1, 0]) / s, 0.25 * s,
                 (a[:, 1, 2] + a[:, 2, 1]) / s], axis=1)  # fmt: skip
        else:
            s = 2.0 * np.sqrt(np.maximum(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1], 1e-300))
            q[sel] = np.stack(
                [(a[:, 1, 0] - a[:, 0, 1]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s,
                 (a[:, 1, 2] + a[:, 2, 1]) / s, 0.25 * s], axis=1)  # fmt: skip
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1.0
    return q


def matrices_to_pose_dicts(T: FloatArray) -> list[dict[str, Any]]:
    """Poses (n, 4, 4) as ``{"position": {x, y, z}, "orientation": {w, x, y, z}}`` dicts."""
    stack = np.asarray(T, dtype=np.float64).reshape(-1, 4, 4)
    p = stack[:, :3, 3].tolist()
    q = matrices_to_quaternions(stack[:, :3, :3]).tolist()
    return [
        {"position": {"x": a[0], "y": a[1], "z": a[2]},
         "orientation": {"w": b[0], "x": b[1], "y": b[2], "z": b[3]}}
        for a, b in zip(p, q, strict=True)
    ]  # fmt: skip
