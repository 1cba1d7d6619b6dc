"""Forward kinematics (vectorised) and the checks of joint vectors and poses."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .elementary import kernel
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


Entry = Any  # a matrix entry: a Python float (a constant of the arm) or an array (n,)


def _is_const(x: Entry) -> bool:
    return type(x) is float


def _mul(a: Entry, x: Entry) -> Entry:
    """a * x, skipping the work where either factor is a constant 0 or +-1."""
    if _is_const(a):
        a, x = x, a
    if _is_const(x):
        if _is_const(a):
            return a * x
        if x == 0.0:
            return 0.0
        if x == 1.0:
            return a
        if x == -1.0:
            return -a
    return a * x


def _add(x: Entry, y: Entry) -> Entry:
    """x + y, skipping a constant 0."""
    if _is_const(x) and x == 0.0:
        return y
    if _is_const(y) and y == 0.0:
        return x
    return x + y


def _sub(x: Entry, y: Entry) -> Entry:
    """x - y, skipping a constant 0."""
    if _is_const(y) and y == 0.0:
        return x
    if _is_const(x) and x == 0.0:
        return -y
    return x - y


def _neg(x: Entry) -> Entry:
    return -x


def _links(
    robot: Robot, ct: FloatArray, st: FloatArray, first: int, last: int,
    cols: list[list[Entry]], p: list[Entry],
) -> tuple[list[list[Entry]], list[Entry]]:
    """Carry rotation columns ``cols[col][row]`` and origin ``p[row]`` through links first..last-1.

    The chain of eq. (1) written on columns: post-multiplying by RotX(alpha) RotZ(theta) mixes
    columns, and each link adds R_{i-1} (a, -d sin(alpha), d cos(alpha)). Entries that are
    constants of the arm (the zeros and ones of the first links) stay Python floats, so the
    first links cost next to nothing; ``ct``, ``st`` hold cos and sin of theta, row j for link
    first + j.
    """
    c0, c1, c2 = cols
    for i in range(first, last):
        a, al, d = float(robot.dh_a[i]), float(robot.dh_alpha[i]), float(robot.dh_d[i])
        ca, sa = math.cos(al), math.sin(al)
        for r in range(3):
            if a:
                p[r] = _add(p[r], _mul(a, c0[r]))
            if d:
                # cos(alpha) as rounded (6e-17 at 90 deg), in this order: poses made by FK stay
                # bit for bit those of earlier versions (the sweeps' near-singular inputs).
                p[r] = _add(_add(p[r], _mul(-d * sa, c1[r])), _mul(d * ca, c2[r]))
        if abs(sa) < 1e-15:
            sa, ca = 0.0, (1.0 if ca > 0 else -1.0)
        elif abs(ca) < 1e-15:
            ca, sa = 0.0, (1.0 if sa > 0 else -1.0)
        # RotX(alpha): a column mix; for alpha = 0 or +-90 deg (most arms) a signed swap.
        if sa == 0.0:
            if ca < 0:
                c1, c2 = [_neg(x) for x in c1], [_neg(x) for x in c2]
        elif ca == 0.0:
            c1, c2 = (c2, [_neg(x) for x in c1]) if sa > 0 else ([_neg(x) for x in c2], c1)
        else:
            c1, c2 = (
                [_add(_mul(ca, x), _mul(sa, y)) for x, y in zip(c1, c2, strict=True)],
                [_sub(_mul(ca, y), _mul(sa, x)) for x, y in zip(c1, c2, strict=True)],
            )
        c, s = ct[i - first], st[i - first]
        c0, c1 = (
            [_add(_mul(c, x), _mul(s, y)) for x, y in zip(c0, c1, strict=True)],
            [_sub(_mul(c, y), _mul(s, x)) for x, y in zip(c0, c1, strict=True)],
        )
    return [c0, c1, c2], p


def _frame6(robot: Robot, qs: FloatArray) -> tuple[list[list[Entry]], list[Entry]]:
    """Frame 6 in frame 0 as entries ``cols[col][row]`` and ``p[row]``, for qs (n, 6) [rad]."""
    # Joint by joint into a (6, n) array: numpy broadcasts a short trailing axis row by row.
    th = np.empty((6, qs.shape[0]))
    for j in range(6):
        np.add(qs[:, j], robot.dh_theta_offset[j], out=th[j])
    eye: list[list[Entry]] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    p0: list[Entry] = [0.0, 0.0, 0.0]
    ct, st = np.cos(th), np.sin(th)
    return _links(robot, ct, st, 0, 6, eye, p0)


def _tool_entries(robot: Robot, qs: FloatArray) -> tuple[list[list[Entry]], list[Entry]]:
    """Tool pose in the world frame as entries ``R[row][col]`` and ``p[row]``."""
    cols, p = _frame6(robot, qs)
    T6t, Tb = robot.T_6_tool, robot.T_world_base
    # Frame 6 -> tool: p += R t, columns mixed by B (often a signed permutation).
    for j in range(3):
        tj = float(T6t[j, 3])
        if tj:
            p = [_add(p[r], _mul(tj, cols[j][r])) for r in range(3)]
    R = [[0.0, 0.0, 0.0] for _ in range(3)]
    for m in range(3):
        for r in range(3):
            acc: Entry = 0.0
            for j in range(3):
                b = float(T6t[j, m])
                if abs(b) >= 1e-15:  # the rounding of a signed permutation is no mixing
                    acc = _add(acc, _mul(b, cols[j][r]))
            R[r][m] = acc
    if not np.array_equal(Tb, np.eye(4)):
        A = Tb[:3, :3]

        def mix(v: list[Entry], off: float) -> list[Entry]:
            out = []
            for r in range(3):
                acc: Entry = float(Tb[r, 3]) * off
                for j in range(3):
                    acc = _add(acc, _mul(float(A[r, j]), v[j]))
                out.append(acc)
            return out

        R = [list(col) for col in zip(*[mix([R[j][m] for j in range(3)], 0.0)
                                        for m in range(3)], strict=True)]
        p = mix(p, 1.0)
    return R, p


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
    R, p = _tool_entries(robot, qs)
    out = np.zeros((4, 4, qs.shape[0]))
    for r in range(3):
        out[r, 3] = p[r]
        for c in range(3):
            out[r, c] = R[r][c]
    out[3, 3] = 1.0
    out = np.ascontiguousarray(np.moveaxis(out, -1, 0))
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
