"""Joints 3-6 from (q1, q2): the elbow-axis subproblem and the orientation, both branches.

Given (q1, q2), E is known; joints 3 and 4 then move W into place (a two-axis subproblem about E:
two branches, the elbow-axis flip) and joints 5 and 6 the orientation (one branch each). The
singularity flags of each candidate are set here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .elementary import atan2, helper, kernel
from .result import ELBOW, SHOULDER, WRIST
from .robot import Robot
from .subproblems import rot_about, sp1_args_about, sp2_about, unit_cs
from .targets import Targets

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Candidates:
    """Full solutions built from (q1, q2) per candidate, k candidates x 2 elbow-axis flips.

    Attributes:
        idx: Pose index of each candidate, (k,).
        q: Joint vectors, (k, 2, 6) [rad].
        ok: Whether the elbow-axis subproblem had a solution, (k,).
        flags: Singularity bits per solution, (k, 2).
    """

    idx: NDArray[np.int64]
    q: FloatArray
    ok: NDArray[np.bool_]
    flags: NDArray[np.int64]


def complete(
    robot: Robot,
    tg: Targets,
    idx: NDArray[np.int64],
    q1: FloatArray,
    q2: FloatArray,
    *,
    seed: FloatArray | None,
    singular_tol: float,
    cs12: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
) -> Candidates:
    """Joints 3-6 for each (q1, q2) candidate, both elbow-axis branches.

    Args:
        robot: The arm.
        tg: Targets of the batch.
        idx: Pose index per candidate, (k,).
        q1, q2: Joint 1 and 2 per candidate, (k,) [rad].
        seed: Seed joint vectors per pose (n, 6) or None: picks the free joint at a singularity.
        singular_tol: Relative tolerance (times the link length) that flags a singularity.
        cs12: cos q1, sin q1, cos q2, sin q2 if known (k,) each; else computed here.
    """
    k = idx.shape[0]
    cs = np.empty((k, 4))
    if cs12 is None:
        cs[:, 0], cs[:, 1] = np.cos(q1), np.sin(q1)
        cs[:, 2], cs[:, 3] = np.cos(q2), np.sin(q2)
    else:
        for i in range(4):
            cs[:, i] = cs12[i]
    has_seed = seed is not None
    q, ok, flags = complete_batch(
        robot.constants, float(singular_tol), np.ascontiguousarray(tg.w),
        tg.R06, np.ascontiguousarray(tg.line_dir),
        np.ascontiguousarray(idx, dtype=np.int64),
        np.ascontiguousarray(q1, dtype=np.float64), np.ascontiguousarray(q2, dtype=np.float64),
        cs, np.ascontiguousarray(seed) if has_seed else np.zeros((1, 6)), has_seed,
    )
    return Candidates(idx, q, ok, flags)


@helper
def complete_one(arm, singular_tol, w, R06, line_dir, q1, q2, c1, s1, c2, s2, seed3, use_seed,
                 out, q34, cs34):
    """Joints 3-6 of one (q1, q2) candidate, both elbow-axis branches, into ``out`` (2, 6).

    ``arm`` is the arm's record (:mod:`hiika.constants`), ``w`` (3,) is W - O, ``R06`` (3, 3)
    frame 6's rotation, ``line_dir`` (3,) the elbow line;
    ``q34`` (1, 2, 2) and ``cs34`` (1, 2, 4) are scratch. Returns ``(ok, flags)``: whether the
    elbow-axis subproblem has a solution, and the singularity bits (the same for both branches).
    """
    h, hs, ax, O, E0, p45 = arm.h, arm.hs, arm.ax, arm.O, arm.E0, arm.p45
    ua, ub, vs, d3, d5 = arm.ua, arm.ub, arm.vs, arm.d3, arm.d5
    # W moved back through joints 1-2, relative to E0: joints 3-4 carry W0 - E0 onto it.
    a0, a1, a2 = rot_about(hs, ax, 0, c1, -s1, w[0], w[1], w[2])
    r0, r1, r2 = rot_about(hs, ax, 1, c2, -s2, a0, a1, a2)
    r0, r1, r2 = r0 + (O[0] - E0[0]), r1 + (O[1] - E0[1]), r2 + (O[2] - E0[2])
    gam2 = sp2_about(hs, ax, 2, 3, p45, r0, r1, r2, q34, cs34, 0)
    ok = gam2 >= -(1e-12 * d5) ** 2
    x0 = r1 * h[2, 2] - r2 * h[2, 1]
    x1 = r2 * h[2, 0] - r0 * h[2, 2]
    x2 = r0 * h[2, 1] - r1 * h[2, 0]
    r_perp = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if use_seed and r_perp <= 1e-13 * d5:
        # Arm stretched (W on axis 3): q3 is free, q5 takes up the rest; q3 from the seed.
        for col in range(2):
            q34[0, col, 0] = seed3
            cs34[0, col, 0], cs34[0, col, 1] = math.cos(seed3), math.sin(seed3)
    f = 0
    if r_perp <= singular_tol * d5:
        f |= ELBOW
    b0, b1, b2 = rot_about(hs, ax, 1, c2, s2, E0[0] - O[0], E0[1] - O[1], E0[2] - O[2])
    e0, e1, e2 = rot_about(hs, ax, 0, c1, s1, b0, b1, b2)
    x0 = e1 * h[0, 2] - e2 * h[0, 1]
    x1 = e2 * h[0, 0] - e0 * h[0, 2]
    x2 = e0 * h[0, 1] - e1 * h[0, 0]
    if math.sqrt(x0 * x0 + x1 * x1 + x2 * x2) <= singular_tol * d3:
        f |= SHOULDER
    if abs(e0 * line_dir[0] + e1 * line_dir[1] + e2 * line_dir[2]) <= singular_tol * d3:
        f |= WRIST
    # Joints 5 and 6 take (R1 R2 R3 R4)^T R06 R0z^T; only its action on axis 6 (joint 5 turns
    # it into place) and on a vector normal to it (joint 6) is needed: R06 ua and R06 ub.
    u0 = R06[0, 0] * ua[0] + R06[0, 1] * ua[1] + R06[0, 2] * ua[2]
    u1 = R06[1, 0] * ua[0] + R06[1, 1] * ua[1] + R06[1, 2] * ua[2]
    u2 = R06[2, 0] * ua[0] + R06[2, 1] * ua[1] + R06[2, 2] * ua[2]
    v0 = R06[0, 0] * ub[0] + R06[0, 1] * ub[1] + R06[0, 2] * ub[2]
    v1 = R06[1, 0] * ub[0] + R06[1, 1] * ub[1] + R06[1, 2] * ub[2]
    v2 = R06[2, 0] * ub[0] + R06[2, 1] * ub[1] + R06[2, 2] * ub[2]
    u0, u1, u2 = rot_about(hs, ax, 0, c1, -s1, u0, u1, u2)
    u0, u1, u2 = rot_about(hs, ax, 1, c2, -s2, u0, u1, u2)
    v0, v1, v2 = rot_about(hs, ax, 0, c1, -s1, v0, v1, v2)
    v0, v1, v2 = rot_about(hs, ax, 1, c2, -s2, v0, v1, v2)
    for col in range(2):
        c3, s3 = cs34[0, col, 0], cs34[0, col, 1]
        c4, s4 = cs34[0, col, 2], cs34[0, col, 3]
        m0, m1, m2 = rot_about(hs, ax, 2, c3, -s3, u0, u1, u2)
        m0, m1, m2 = rot_about(hs, ax, 3, c4, -s4, m0, m1, m2)
        n0, n1, n2 = rot_about(hs, ax, 2, c3, -s3, v0, v1, v2)
        n0, n1, n2 = rot_about(hs, ax, 3, c4, -s4, n0, n1, n2)
        y, x = sp1_args_about(hs, ax, 4, hs[5, 0], hs[5, 1], hs[5, 2], m0, m1, m2)
        out[col, 4] = atan2(y, x)
        c5, s5 = unit_cs(y, x)
        n0, n1, n2 = rot_about(hs, ax, 4, c5, -s5, n0, n1, n2)
        y, x = sp1_args_about(hs, ax, 5, vs[0], vs[1], vs[2], n0, n1, n2)
        out[col, 0] = q1
        out[col, 1] = q2
        out[col, 2] = q34[0, col, 0]
        out[col, 3] = q34[0, col, 1]
        out[col, 5] = atan2(y, x)
    return ok, f


@kernel
def complete_batch(K, singular_tol, w, R06, line_dir, idx, q1, q2, cs12, seed, has_seed):
    """Joints 3-6 for each (q1, q2) candidate, both elbow-axis branches (see :func:`complete`).

    Args:
        K: The arm's record (:mod:`hiika.constants`).
        singular_tol: Relative tolerance of the flags.
        w: W - O per pose, (n, 3) [m]; R06: frame 6 rotation per pose, (n, 3, 3);
            line_dir: elbow line direction per pose, (n, 3).
        idx: Pose of each candidate, (k,); q1, q2: (k,) [rad]; cs12: (k, 4) their
            (cos q1, sin q1, cos q2, sin q2).
        seed: (n, 6) seeds (any (1, 6) array when ``has_seed`` is False) [rad].

    Returns:
        ``(q, ok, flags)``: (k, 2, 6) [rad], (k,) bool, (k, 2) int64.
    """
    arm = K[0]
    k = idx.shape[0]
    q = np.empty((k, 2, 6))
    ok = np.empty(k, dtype=np.bool_)
    flags = np.zeros((k, 2), dtype=np.int64)
    q34 = np.empty((1, 2, 2))
    cs34 = np.empty((1, 2, 4))
    for i in range(k):
        j = idx[i]
        ok[i], f = complete_one(
            arm, singular_tol, w[j], R06[j], line_dir[j], q1[i], q2[i], cs12[i, 0], cs12[i, 1],
            cs12[i, 2], cs12[i, 3], seed[j, 2] if has_seed else 0.0, has_seed, q[i], q34, cs34)
        flags[i, 0] = f
        flags[i, 1] = f
    return q, ok, flags
