"""Conversions at the API edge: 4x4 matrices -> named-field poses, quaternions (w, x, y, z).

The other way, request poses -> matrices, is the planner's (:func:`planner.pose_matrices`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from hiika import matrices_to_quaternions

FloatArray = NDArray[np.float64]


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
