"""The requested poses as the solvers' targets in the DH base frame (frame 0).

Given a tool pose, the wrist point W and the axis z6 of joint 6 are fixed; the elbow point E lies
on the line of intersection of two planes, and where it meets a sphere (:func:`elbow_line`, once
for every solver; :func:`reach_reasons` says why a pose has none). :func:`pose_frame` does this
for one pose, :func:`targets` for a batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .elementary import helper, kernel
from .robot import Robot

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


#: Codes of :func:`elbow_line`: the line meets the sphere, or why there is no elbow point.
REACHED, TOO_FAR, TOO_NEAR, NO_LINE = 0, 1, 2, 3


@helper
def elbow_line(arm, w, z):
    """The line of elbow points against the sphere |E - O| = d3: ``(P0, P1, P2, t2, code)``.

    E lies on the sphere |E - O| = d3, on the sphere |E - W| = d5 (whose intersection with the
    first is the plane (E - O) . w = kw) and on the plane (E - W) . z = c56 (axis 5 keeps its
    angle to axis 6). The two planes meet in the line P + s (w x z) / |w x z|; P = alpha w +
    beta z is its point nearest O, and the line meets the sphere at s = +-t, t^2 = d3^2 - |P|^2.

    ``arm`` is the arm's record (:mod:`hiika.constants`), ``w`` = W - O [m] and ``z`` axis 6,
    (3,) each. Returns P [m], t^2 [m^2] (negative: the line misses the sphere) and ``code``:
    :data:`REACHED`, or why there is no elbow point: the wrist point beyond the reach d3 + d5
    (:data:`TOO_FAR`), nearer than |d3 - d5| (:data:`TOO_NEAR`), or no line, or one that misses
    the sphere (:data:`NO_LINE`: the orientation is not reachable at this wrist point); P and
    t^2 are 0 where the planes are parallel.
    """
    d3, d5, c56 = arm.d3, arm.d5, arm.c56
    tol = 1e-9 * (d3 + d5)
    z0, z1, z2 = z[0], z[1], z[2]
    ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    nw = math.sqrt(ww)
    if nw > d3 + d5 + tol:
        return 0.0, 0.0, 0.0, 0.0, TOO_FAR
    if nw < abs(d3 - d5) - tol:
        return 0.0, 0.0, 0.0, 0.0, TOO_NEAR
    kw = 0.5 * (d3 * d3 + nw * nw - d5 * d5)
    wz = w[0] * z0 + w[1] * z1 + w[2] * z2
    kz = wz + c56
    zz = z0 * z0 + z1 * z1 + z2 * z2
    det = ww * zz - wz * wz
    if not det > 1e-24 * max(ww, 1e-300):
        return 0.0, 0.0, 0.0, 0.0, NO_LINE
    al = (kw * zz - kz * wz) / det
    be = (kz * ww - kw * wz) / det
    P0 = al * w[0] + be * z0
    P1 = al * w[1] + be * z1
    P2 = al * w[2] + be * z2
    t2 = d3 * d3 - (P0 * P0 + P1 * P1 + P2 * P2)
    return P0, P1, P2, t2, (NO_LINE if t2 < -2.0 * d3 * tol else REACHED)


@kernel
def elbow_lines(K, w, z):
    """:func:`elbow_line` for each pose: ``(P (n, 3) [m], t2 (n,) [m^2], code (n,))``."""
    arm = K[0]
    n = w.shape[0]
    P = np.empty((n, 3))
    t2 = np.empty(n)
    code = np.empty(n, dtype=np.int64)
    for i in range(n):
        P[i, 0], P[i, 1], P[i, 2], t2[i], code[i] = elbow_line(arm, w[i], z[i])
    return P, t2, code


def reach_reasons(robot: Robot, tg: Targets) -> tuple[list[str], FloatArray, FloatArray]:
    """Why a pose has no elbow point, and the line-sphere data (:func:`elbow_line` per pose).

    Returns:
        ``(reasons, P0, t2)``: per pose "" or the reason; the line point closest to O (n, 3) [m];
        the squared half chord t^2 (n,) [m^2] (negative: the line misses the sphere).
    """
    g = robot.geometry
    P0, t2, code = elbow_lines(robot.constants, np.ascontiguousarray(tg.w),
                               np.ascontiguousarray(tg.z))
    reasons = [""] * code.shape[0]
    # Strings only for the (few) poses out of reach.
    for i in np.nonzero(code != REACHED)[0]:
        nw = float(np.linalg.norm(tg.w[i]))
        if code[i] == TOO_FAR:
            reasons[i] = (
                f"wrist point too far: {nw:.6g} m from the shoulder, reach {g.d3 + g.d5:.6g} m"
            )
        elif code[i] == TOO_NEAR:
            reasons[i] = (
                f"wrist point too near: {nw:.6g} m from the shoulder, "
                f"minimum {abs(g.d3 - g.d5):.6g} m"
            )
        else:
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
