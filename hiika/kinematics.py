"""Vectorised forward kinematics and the checks shared by every solver."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidJoints, InvalidPose
from .robot import Robot

FloatArray = NDArray[np.float64]


def check_joints(q: ArrayLike) -> FloatArray:
    """Return ``q`` as float64 of shape (6,) or (n, 6).

    Raises:
        InvalidJoints: wrong shape or a non-finite value (naming the row).
    """
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 6:
        raise InvalidJoints(None, f"expected shape (6,) or (n, 6), got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        row = int(np.argwhere(bad)[0][0]) if arr.ndim == 2 else None
        raise InvalidJoints(row, "values must be finite")
    return arr


def check_poses(T: ArrayLike, tol: float = 1e-6) -> FloatArray:
    """Return ``T`` as float64 of shape (4, 4) or (n, 4, 4) after checking it is rigid.

    Args:
        T: Pose or stack of poses.
        tol: Allowed deviation of R^T R from identity and of det R from 1.

    Raises:
        InvalidPose: wrong shape, non-finite values, bottom row not (0, 0, 0, 1), or a rotation
            block that is not orthonormal with determinant +1 (naming the pose index).
    """
    arr = np.asarray(T, dtype=np.float64)
    if arr.ndim not in (2, 3) or arr.shape[-2:] != (4, 4):
        raise InvalidPose(None, f"expected shape (4, 4) or (n, 4, 4), got {arr.shape}")
    stack = arr.reshape(-1, 4, 4)
    single = arr.ndim == 2

    def fail(mask: NDArray[np.bool_], reason: str) -> None:
        if mask.any():
            raise InvalidPose(None if single else int(np.argmax(mask)), reason)

    fail(~np.all(np.isfinite(stack), axis=(1, 2)), "values must be finite")
    fail(np.any(np.abs(stack[:, 3] - [0, 0, 0, 1]) > tol, axis=1), "bottom row must be 0 0 0 1")
    R = stack[:, :3, :3]
    ortho = np.max(np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)), axis=(1, 2))
    fail(ortho > tol, f"rotation block is not orthonormal (|R^T R - I| > {tol:g})")
    fail(np.linalg.det(R) < 0, "rotation block is a reflection (det R = -1)")
    return arr


def _dh_stack(a: float, alpha: float, d: float, theta: FloatArray) -> FloatArray:
    """Modified DH transforms for many joint angles, shape (n, 4, 4)."""
    n = theta.shape[0]
    ca, sa = np.cos(alpha), np.sin(alpha)
    ct, st = np.cos(theta), np.sin(theta)
    T = np.zeros((n, 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 0, 3] = ct, -st, a
    T[:, 1, 0], T[:, 1, 1], T[:, 1, 2], T[:, 1, 3] = st * ca, ct * ca, -sa, -d * sa
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2], T[:, 2, 3] = st * sa, ct * sa, ca, d * ca
    T[:, 3, 3] = 1.0
    return T


def link_frames(robot: Robot, qs: FloatArray) -> FloatArray:
    """Frames 1..6 in the DH base frame, shape (n, 6, 4, 4), for joint vectors (n, 6) [rad]."""
    n = qs.shape[0]
    out = np.empty((n, 6, 4, 4))
    T = np.broadcast_to(np.eye(4), (n, 4, 4))
    for i in range(6):
        theta = qs[:, i] + robot.dh_theta_offset[i]
        T = T @ _dh_stack(robot.dh_a[i], robot.dh_alpha[i], robot.dh_d[i], theta)
        out[:, i] = T
    return out


def _fk_columns(robot: Robot, qs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Frame 6 in frame 0 as rotation columns (3, 3, n) and origin (3, n), for qs (n, 6).

    The chain of eq. (1) written on columns: post-multiplying by RotX(alpha) RotZ(theta) mixes
    columns, and each link adds R_{i-1} (a, -d sin(alpha), d cos(alpha)). Contiguous (3, n)
    arrays make it several times faster than stacked 4x4 products.
    """
    n = qs.shape[0]
    c0 = np.zeros((3, n))
    c1 = np.zeros((3, n))
    c2 = np.zeros((3, n))
    c0[0], c1[1], c2[2] = 1.0, 1.0, 1.0
    p = np.zeros((3, n))
    th = (qs + robot.dh_theta_offset).T
    ct, st = np.cos(th), np.sin(th)
    for i in range(6):
        a, al, d = robot.dh_a[i], robot.dh_alpha[i], robot.dh_d[i]
        ca, sa = np.cos(al), np.sin(al)
        if a:
            p = p + a * c0
        if d:
            p = p + (-d * sa) * c1 + (d * ca) * c2
        # RotX(alpha): a column mix; for alpha = 0 or +-90 deg (most arms) just a swap.
        if abs(sa) < 1e-15:
            if ca < 0:
                c1, c2 = -c1, -c2
        elif abs(ca) < 1e-15:
            c1, c2 = (c2, -c1) if sa > 0 else (-c2, c1)
        else:
            c1, c2 = ca * c1 + sa * c2, ca * c2 - sa * c1
        c0, c1 = ct[i] * c0 + st[i] * c1, ct[i] * c1 - st[i] * c0
    return (c0, c1, c2), p


def tool_columns(robot: Robot, qs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Tool pose in the world frame as rotation (3, 3, n) [row, col, k] and origin (3, n)."""
    cols, p = _fk_columns(robot, qs)
    T6t, Tb = robot.T_6_tool, robot.T_world_base
    B, t = T6t[:3, :3], T6t[:3, 3]
    # Frame 6 -> tool: p += R t, columns mixed by B (often a signed permutation).
    for lcol, tl in zip(cols, t, strict=True):
        if tl:
            p = p + tl * lcol
    out_cols = []
    for m in range(3):
        acc = None
        for lcol, b in zip(cols, B[:, m], strict=True):
            if abs(b) < 1e-15:
                continue
            term = lcol if b == 1.0 else (-lcol if b == -1.0 else b * lcol)
            acc = term if acc is None else acc + term
        out_cols.append(np.zeros_like(p) if acc is None else acc)
    if not np.array_equal(Tb, np.eye(4)):
        A = Tb[:3, :3]
        out_cols = [A @ c for c in out_cols]
        p = A @ p + Tb[:3, 3, None]
    return np.stack(out_cols, axis=1), p


def fk_errors(robot: Robot, qs: FloatArray, T: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Position [m] and orientation [rad] error of FK(qs) (n, 6) against poses T (n, 4, 4).

    The same measure as :func:`pose_errors`, computed on columns without building 4x4 stacks.
    """
    R, p = tool_columns(robot, qs)
    Rt = np.moveaxis(T[:, :3, :3], 0, -1)  # (3, 3, n)
    dp = np.sqrt(np.sum((p - T[:, :3, 3].T) ** 2, axis=0))

    def d(a: int, b: int) -> FloatArray:  # (Rt^T R)_ab
        return Rt[0, a] * R[0, b] + Rt[1, a] * R[1, b] + Rt[2, a] * R[2, b]

    tr = d(0, 0) + d(1, 1) + d(2, 2)
    sx, sy, sz = d(2, 1) - d(1, 2), d(0, 2) - d(2, 0), d(1, 0) - d(0, 1)
    ang = np.arctan2(0.5 * np.sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (tr - 1.0))
    return dp, ang


def forward_kinematics(robot: Robot, q: ArrayLike) -> FloatArray:
    """Tool pose in the world frame for one or many joint vectors.

    Args:
        robot: The arm.
        q: Joint vector, shape (6,) or (n, 6) [rad].

    Returns:
        ``T_world_tool``, shape (4, 4) or (n, 4, 4) [m].

    Raises:
        InvalidJoints: wrong shape or non-finite values.
    """
    arr = check_joints(q)
    qs = arr.reshape(-1, 6)
    R, p = tool_columns(robot, qs)
    out = np.zeros((qs.shape[0], 4, 4))
    out[:, :3, :3] = np.moveaxis(R, -1, 0)
    out[:, :3, 3] = p.T
    out[:, 3, 3] = 1.0
    return out[0] if arr.ndim == 1 else out


def pose_errors(T_a: ArrayLike, T_b: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Position [m] and orientation [rad] distance between poses, each shape (...,).

    The orientation distance is the angle of ``R_a^T R_b``, computed with atan2 so that it is
    accurate near zero.
    """
    A, B = np.asarray(T_a), np.asarray(T_b)
    dp = np.linalg.norm(A[..., :3, 3] - B[..., :3, 3], axis=-1)
    Rd = np.swapaxes(A[..., :3, :3], -1, -2) @ B[..., :3, :3]
    tr = np.trace(Rd, axis1=-2, axis2=-1)
    skew = np.stack(
        [
            Rd[..., 2, 1] - Rd[..., 1, 2],
            Rd[..., 0, 2] - Rd[..., 2, 0],
            Rd[..., 1, 0] - Rd[..., 0, 1],
        ],
        axis=-1,
    )
    ang = np.arctan2(0.5 * np.linalg.norm(skew, axis=-1), 0.5 * (tr - 1.0))
    return dp, ang
