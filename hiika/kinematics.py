"""Forward kinematics (vectorised) and the checks of joint vectors and poses."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .elementary import helper, kernel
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

    first = pose_faults(np.require(stack, np.float64, ["C", "W"]), float(tol))
    reasons = (
        "values must be finite",
        "bottom row must be 0 0 0 1",
        f"rotation block is not orthonormal (|R^T R - I| > {tol:g})",
        "rotation block is a reflection (det R = -1)",
    )
    for idx, reason in zip(first.tolist(), reasons, strict=True):
        if idx >= 0:
            raise InvalidPose(None if single else idx, reason)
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
    out = tool_poses(robot.constants, np.ascontiguousarray(arr.reshape(-1, 6)))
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


@kernel
def pose_faults(T, tol):
    """The first pose of T (n, 4, 4) failing each rigid-transform condition, or -1 (4,).

    The conditions, in the order :func:`hiika.kinematics.check_poses` reports them: a
    non-finite value; a bottom row off (0, 0, 0, 1) by more than ``tol``; a rotation block with
    |R^T R - I| > tol (or NaN); det R < 0.
    """
    first = np.full(4, -1, dtype=np.int64)
    for i in range(T.shape[0]):
        finite = True
        for r in range(4):
            for c in range(4):
                finite &= math.isfinite(T[i, r, c])
        bottom = (abs(T[i, 3, 0]) > tol or abs(T[i, 3, 1]) > tol or abs(T[i, 3, 2]) > tol
                  or abs(T[i, 3, 3] - 1.0) > tol)
        ortho = True  # every |c_a . c_b - delta_ab| <= tol (NaN fails)
        for a in range(3):
            for b in range(a, 3):
                x = T[i, 0, a] * T[i, 0, b] + T[i, 1, a] * T[i, 1, b] + T[i, 2, a] * T[i, 2, b]
                if a == b:
                    x -= 1.0
                ortho &= abs(x) <= tol
        R = T[i]
        det = (R[0, 0] * (R[1, 1] * R[2, 2] - R[2, 1] * R[1, 2])
               + R[1, 0] * (R[2, 1] * R[0, 2] - R[0, 1] * R[2, 2])
               + R[2, 0] * (R[0, 1] * R[1, 2] - R[1, 1] * R[0, 2]))
        for k, bad in enumerate((not finite, bottom, not ortho, det < 0)):
            if bad and first[k] < 0:
                first[k] = i
    return first


@kernel
def tool_poses(K, qs):
    """``T_world_tool`` (n, 4, 4) [m] for joint vectors qs (n, 6) [rad] by :func:`frame6`.

    ``K`` is the arm's record (:mod:`hiika.constants`). Cosines and sines by libm (any finite
    angle); the accuracy check's :func:`hiika.verify.fk_error` takes them from ``cos_sin``.
    """
    arm = K[0]
    B, Tb = arm.B, arm.Tb
    n = qs.shape[0]
    out = np.zeros((n, 4, 4))
    S = np.empty((2, 6))
    F = np.empty((3, 4))  # frame 6 in frame 0, then the tool in frame 0
    for i in range(n):
        for j in range(6):
            th = qs[i, j] + arm.off[j]
            S[0, j], S[1, j] = math.cos(th), math.sin(th)
        x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2 = frame6(arm, S)
        # Frame 6 -> tool: p += R t, the columns mixed by B (often a signed permutation).
        F[0, 3] = ((p0 + B[0, 3] * x0) + B[1, 3] * y0) + B[2, 3] * z0
        F[1, 3] = ((p1 + B[0, 3] * x1) + B[1, 3] * y1) + B[2, 3] * z1
        F[2, 3] = ((p2 + B[0, 3] * x2) + B[1, 3] * y2) + B[2, 3] * z2
        for m in range(3):
            F[0, m] = (B[0, m] * x0 + B[1, m] * y0) + B[2, m] * z0
            F[1, m] = (B[0, m] * x1 + B[1, m] * y1) + B[2, m] * z1
            F[2, m] = (B[0, m] * x2 + B[1, m] * y2) + B[2, m] * z2
        # World <- frame 0.
        for r in range(3):
            for c in range(3):
                out[i, r, c] = (Tb[r, 0] * F[0, c] + Tb[r, 1] * F[1, c]) + Tb[r, 2] * F[2, c]
            out[i, r, 3] = ((Tb[r, 3] + Tb[r, 0] * F[0, 3]) + Tb[r, 1] * F[1, 3]) + (
                Tb[r, 2] * F[2, 3])
        out[i, 3, 3] = 1.0
    return out


@helper
def frame6(arm, S):
    """Frame 6 in frame 0: rotation columns x, y, z and origin p, 12 numbers (row-wise each).

    The chain of eq. (1), modified DH T_i = Rot_x(alpha) Trans_x(a) Rot_z(theta) Trans_z(d),
    carried on the columns: each link adds R_{i-1} (a, -d sin(alpha), d cos(alpha)), then
    mixes the columns by Rot_x(alpha) (``cr``, ``sr``: a signed swap for alpha = 0, +-90 deg)
    and Rot_z(theta). ``arm`` is the arm's record (:mod:`hiika.constants`); ``S`` (2, 6) holds
    cos and sin of theta = q + offset.
    """
    a, ca, sa, d, cr, sr = arm.a, arm.ca, arm.sa, arm.d, arm.cr, arm.sr
    x0, x1, x2 = 1.0, 0.0, 0.0
    y0, y1, y2 = 0.0, 1.0, 0.0
    z0, z1, z2 = 0.0, 0.0, 1.0
    p0, p1, p2 = 0.0, 0.0, 0.0
    for i in range(6):
        ct, st = S[0, i], S[1, i]
        p0 += a[i] * x0
        p1 += a[i] * x1
        p2 += a[i] * x2
        # cos(alpha) as rounded (6e-17 at 90 deg) in the offset: poses made by FK stay bit for
        # bit those of earlier versions (the sweeps' near-singular inputs).
        u, v = -d[i] * sa[i], d[i] * ca[i]
        p0 = (p0 + u * y0) + v * z0
        p1 = (p1 + u * y1) + v * z1
        p2 = (p2 + u * y2) + v * z2
        c, s = cr[i], sr[i]
        y0, z0 = c * y0 + s * z0, c * z0 - s * y0
        y1, z1 = c * y1 + s * z1, c * z1 - s * y1
        y2, z2 = c * y2 + s * z2, c * z2 - s * y2
        x0, y0 = ct * x0 + st * y0, ct * y0 - st * x0
        x1, y1 = ct * x1 + st * y1, ct * y1 - st * x1
        x2, y2 = ct * x2 + st * y2, ct * y2 - st * x2
    return x0, x1, x2, y0, y1, y2, z0, z1, z2, p0, p1, p2
