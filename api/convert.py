"""Conversions at the API edge: named-field poses <-> 4x4 matrices, quaternions (w, x, y, z)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hiika import matrices_to_quaternions, quaternions_to_matrices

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


def matrices_to_pose_dicts(T: FloatArray) -> list[dict[str, Any]]:
    """Poses (n, 4, 4) as ``{"position": {x, y, z}, "orientation": {w, x, y, z}}`` dicts."""
    stack = np.asarray(T, dtype=np.float64).reshape(-1, 4, 4)
    p = stack[:, :3, 3].tolist()
    q = np.stack(matrices_to_quaternions(stack[:, :3, :3]), axis=1).tolist()
    return [
        {"position": {"x": a[0], "y": a[1], "z": a[2]},
         "orientation": {"w": b[0], "x": b[1], "y": b[2], "z": b[3]}}
        for a, b in zip(p, q, strict=True)
    ]  # fmt: skip
