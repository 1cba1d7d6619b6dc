"""The requested poses as the solvers' targets in the DH base frame (frame 0).

Given a tool pose, the wrist point W and the axis z6 of joint 6 are fixed; the elbow point E lies
on the line of intersection of two planes (see :func:`reach_reasons`). :func:`pose_frame` does
this for one pose, :func:`targets` for a batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .elementary import helper, kernel
from .robot import Robot
from .subproblems import dot3, norm3

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Targets:
    """Per-pose quantities in the DH base frame (frame 0), batch of n.

    Attributes:
        T_world_tool: The requested poses, (n, 4, 4).
        R06: Frame 6's rotation in frame 0, (n, 3, 3).
        w: W - O, (n, 3) [m].
        z: Axis of joint 6, (n, 3).
        line_dir: Unit direction of the line of possible elbow points (w x z), (n, 3); zero
            where w x z = 0.
        Tp: The tool point in frame 0, (n, 3) [m].
        TR: The tool rotation in frame 0 times the tool rotation's transpose (R_0_tool B^T), so
            that FK's R_0_6 compares with it, (n, 3, 3).
    """

    T_world_tool: FloatArray
    R06: FloatArray
    w: FloatArray
    z: FloatArray
    line_dir: FloatArray
    Tp: FloatArray
    TR: FloatArray


def targets(robot: Robot, T: FloatArray) -> Targets:
    """Express the requested tool poses (n, 4, 4) as frame-6 targets in frame 0 (pose_frame)."""
    return Targets(T, *targets_batch(robot.constants, np.ascontiguousarray(T, dtype=np.float64)))


@kernel
def targets_batch(K, T):
    """:func:`pose_frame` for each pose of T (n, 4, 4): ``(R06, w, z, line_dir, Tp, TR)``."""
    arm = K[0]
    n = T.shape[0]
    R06 = np.empty((n, 3, 3))
    w = np.empty((n, 3))
    z = np.empty((n, 3))
    ld = np.empty((n, 3))
    Tp = np.empty((n, 3))
    TR = np.empty((n, 3, 3))
    A = np.empty((3, 4))
    for i in range(n):
        if not pose_frame(arm, T[i], A, R06[i], w[i], z[i], ld[i], Tp[i], TR[i]):
            ld[i, 0], ld[i, 1], ld[i, 2] = 0.0, 0.0, 0.0
    return R06, w, z, ld, Tp, TR


def reach_reasons(robot: Robot, tg: Targets) -> tuple[list[str], FloatArray, FloatArray]:
    """Why a pose has no elbow point, and the line-sphere data (shared by the solvers' reports).

    Returns:
        ``(reasons, P0, t2)``: per pose "" or the reason; the line point closest to O (n, 3) [m];
        the squared half chord t^2 (n,) [m^2] (negative: the line misses the sphere).
    """
    g = robot.geometry
    w, z = tg.w, tg.z
    nw = norm3(w)
    kw = 0.5 * (g.d3**2 + nw**2 - g.d5**2)
    kz = dot3(w, z) + g.c56
    ww, wz, zz = nw**2, dot3(w, z), dot3(z, z)
    det = ww * zz - wz**2
    safe = np.where(det > 0, det, 1.0)
    alpha = (kw * zz - kz * wz) / safe
    beta = (kz * ww - kw * wz) / safe
    P0 = alpha[:, None] * w + beta[:, None] * z
    t2 = g.d3**2 - dot3(P0, P0)
    tol = 1e-9 * (g.d3 + g.d5)
    far = nw > g.d3 + g.d5 + tol
    close = ~far & (nw < abs(g.d3 - g.d5) - tol)
    plane = ~far & ~close & ((det <= 1e-24 * np.maximum(ww, 1e-300)) | (t2 < -2.0 * g.d3 * tol))
    reasons = [""] * w.shape[0]
    # Strings only for the (few) poses out of reach.
    for i in np.nonzero(far)[0]:
        reasons[i] = (
            f"wrist point too far: {nw[i]:.6g} m from the shoulder, reach {g.d3 + g.d5:.6g} m"
        )
    for i in np.nonzero(close)[0]:
        reasons[i] = (
            f"wrist point too near: {nw[i]:.6g} m from the shoulder, "
            f"minimum {abs(g.d3 - g.d5):.6g} m"
        )
    for i in np.nonzero(plane)[0]:
        reasons[i] = "orientation not reachable at this wrist position"
    return reasons, P0, t2


@helper
def pose_frame(arm, Ti, A, R06, w, z, ld, Tp, TR):
    """One tool pose Ti (4, 4) as the solvers' targets, written into the (3,)/(3, 3) arrays.

    ``arm`` is the arm's record (:mod:`hiika.constants`).
    ``R06`` frame 6's rotation in frame 0 (Tb^-1 Ti B^-1), ``w`` = W - O, ``z`` axis 6, ``ld`` the
    unit direction of the line of elbow points (w x z), ``Tp``, ``TR`` the FK check's target
    (see :func:`fk_error`); ``A`` (3, 4) is scratch. Returns False where w x z = 0 (no line).
    """
    Tbi, Bi, BRt, wrist6, z6, O = arm.Tbi, arm.Bi, arm.BRt, arm.wrist6, arm.z6, arm.O
    for r in range(3):
        for c in range(4):
            A[r, c] = Tbi[r, 0] * Ti[0, c] + Tbi[r, 1] * Ti[1, c] + (
                Tbi[r, 2] * Ti[2, c]) + Tbi[r, 3] * Ti[3, c]
    for r in range(3):
        Tp[r] = A[r, 3]
        for c in range(3):
            R06[r, c] = A[r, 0] * Bi[0, c] + A[r, 1] * Bi[1, c] + A[r, 2] * Bi[2, c]
            TR[r, c] = A[r, 0] * BRt[0, c] + A[r, 1] * BRt[1, c] + A[r, 2] * BRt[2, c]
        p = A[r, 0] * Bi[0, 3] + A[r, 1] * Bi[1, 3] + A[r, 2] * Bi[2, 3] + A[r, 3]
        w[r] = R06[r, 0] * wrist6[0] + R06[r, 1] * wrist6[1] + R06[r, 2] * wrist6[2] + p - O[r]
    for r in range(3):
        z[r] = R06[r, 0] * z6[0] + R06[r, 1] * z6[1] + R06[r, 2] * z6[2]
    L0 = w[1] * z[2] - w[2] * z[1]
    L1 = w[2] * z[0] - w[0] * z[2]
    L2 = w[0] * z[1] - w[1] * z[0]
    nL = math.sqrt(L0 * L0 + L1 * L1 + L2 * L2)
    if not nL > 0.0:
        return False
    ld[0], ld[1], ld[2] = L0 / nL, L1 / nL, L2 / nL
    return True
