"""Rotations about the arm's axes and the Paden-Kahan subproblems, compiled.

:func:`rot_about`, :func:`sp1_args_about` and :func:`sp2_about` rotate about the arm's own axes,
given with codes that make a rotation about a coordinate axis exact; every kernel uses them.
:func:`shoulder_batch` and :func:`axis_angle` apply them to batches for the numpy paths.
:func:`cross`, :func:`dot3` and :func:`norm3` are the vector operations of those paths.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .elementary import atan2, helper, kernel

FloatArray = NDArray[np.float64]


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product of 3-vectors along the last axis (broadcasting), without np.cross overhead."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    x = a1 * b2 - a2 * b1
    out = np.empty((*np.shape(x), 3))
    out[..., 0] = x
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def dot3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot product of 3-vectors along the last axis (broadcasting), shape (...,).

    The same sum, in the same order, as ``np.sum(a * b, axis=-1)`` (so the same rounding), in
    a fifth of the time on long stacks: numpy reduces a short last axis row by row.
    """
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def norm3(v: FloatArray) -> FloatArray:
    """Euclidean norm of 3-vectors along the last axis, as ``np.linalg.norm(v, axis=-1)``."""
    return np.sqrt(dot3(v, v))


@helper
def rot_about(H, ax, i, c, s, v0, v1, v2):
    """v rotated about the unit axis H[i] by the angle with cosine c and sine s (Rodrigues).

    ``ax[i]`` is m (0-2) for an axis +e_m, m + 3 for -e_m, -1 for any other: a rotation about
    a coordinate axis leaves that component of v exactly as it is.
    """
    m = ax[i]
    if m >= 3:
        m -= 3
        s = -s
    if m == 0:
        return v0, c * v1 - s * v2, s * v1 + c * v2
    if m == 1:
        return c * v0 + s * v2, v1, c * v2 - s * v0
    if m == 2:
        return c * v0 - s * v1, s * v0 + c * v1, v2
    h = H[i]
    hv = h[0] * v0 + h[1] * v1 + h[2] * v2
    w = (1.0 - c) * hv
    x0 = (h[1] * v2 - h[2] * v1) * s + c * v0 + w * h[0]
    x1 = (h[2] * v0 - h[0] * v2) * s + c * v1 + w * h[1]
    x2 = (h[0] * v1 - h[1] * v0) * s + c * v2 + w * h[2]
    return x0, x1, x2


@helper
def sp1_args_about(H, ax, i, p0, p1, p2, q0, q1, q2):
    """((p' x q') . h, p' . q') for the parts p', q' of p and q normal to the unit axis H[i]."""
    m = ax[i]
    if m >= 0:
        sign = 1.0
        if m >= 3:
            m -= 3
            sign = -1.0
        if m == 0:
            return sign * (p1 * q2 - p2 * q1), p1 * q1 + p2 * q2
        if m == 1:
            return sign * (p2 * q0 - p0 * q2), p2 * q2 + p0 * q0
        return sign * (p0 * q1 - p1 * q0), p0 * q0 + p1 * q1
    h = H[i]
    ph = p0 * h[0] + p1 * h[1] + p2 * h[2]
    qh = q0 * h[0] + q1 * h[1] + q2 * h[2]
    a0, a1, a2 = p0 - ph * h[0], p1 - ph * h[1], p2 - ph * h[2]
    b0, b1, b2 = q0 - qh * h[0], q1 - qh * h[1], q2 - qh * h[2]
    y = (a1 * b2 - a2 * b1) * h[0] + (a2 * b0 - a0 * b2) * h[1] + (a0 * b1 - a1 * b0) * h[2]
    x = a0 * b0 + a1 * b1 + a2 * b2
    return y, x


@helper
def unit_cs(y, x):
    """Cosine and sine of atan2(y, x) from its arguments; (1, 0) where both are zero."""
    nrm = math.sqrt(x * x + y * y)
    if nrm == 0.0:
        return 1.0, 0.0
    inv = 1.0 / nrm
    return x * inv, y * inv


@helper
def sp2_about(H, ax, ia, ib, p, r0, r1, r2, out_q, out_cs, row):
    """Both solutions of R(ha, qa) R(hb, qb) p = r into out_q[row, col, 0:2] = (qa, qb).

    The axes are ha = H[ia], hb = H[ib] (codes ``ax`` as in :func:`rot_about`).

    ``out_cs[row, col]`` gets (cos qa, sin qa, cos qb, sin qb). Returns gamma^2 (negative when
    there is no solution), computed from the parts of r and p normal to each axis.
    """
    ha, hb = H[ia], H[ib]
    n0 = ha[1] * hb[2] - ha[2] * hb[1]
    n1 = ha[2] * hb[0] - ha[0] * hb[2]
    n2 = ha[0] * hb[1] - ha[1] * hb[0]
    cth = ha[0] * hb[0] + ha[1] * hb[1] + ha[2] * hb[2]
    den = 1.0 - cth * cth
    ra = r0 * ha[0] + r1 * ha[1] + r2 * ha[2]
    pb = p[0] * hb[0] + p[1] * hb[1] + p[2] * hb[2]
    alpha = (ra - cth * pb) / den
    beta = (pb - cth * ra) / den
    nn = n0 * n0 + n1 * n1 + n2 * n2
    # The squared out-of-plane part from the components normal to each axis (preserved by the
    # rotations), subtracting the smaller term: accurate where gamma is small.
    if beta * beta <= alpha * alpha:
        x0 = r1 * ha[2] - r2 * ha[1]
        x1 = r2 * ha[0] - r0 * ha[2]
        x2 = r0 * ha[1] - r1 * ha[0]
        gamma2 = (x0 * x0 + x1 * x1 + x2 * x2) / nn - beta * beta
    else:
        x0 = p[1] * hb[2] - p[2] * hb[1]
        x1 = p[2] * hb[0] - p[0] * hb[2]
        x2 = p[0] * hb[1] - p[1] * hb[0]
        gamma2 = (x0 * x0 + x1 * x1 + x2 * x2) / nn - alpha * alpha
    gamma = math.sqrt(gamma2) if gamma2 > 0.0 else 0.0
    for col in range(2):
        sg = gamma if col == 0 else -gamma
        c0 = alpha * ha[0] + beta * hb[0] + sg * n0
        c1 = alpha * ha[1] + beta * hb[1] + sg * n1
        c2 = alpha * ha[2] + beta * hb[2] + sg * n2
        y, x = sp1_args_about(H, ax, ib, p[0], p[1], p[2], c0, c1, c2)
        out_q[row, col, 1] = atan2(y, x)
        out_cs[row, col, 2], out_cs[row, col, 3] = unit_cs(y, x)
        y, x = sp1_args_about(H, ax, ia, c0, c1, c2, r0, r1, r2)
        out_q[row, col, 0] = atan2(y, x)
        out_cs[row, col, 0], out_cs[row, col, 1] = unit_cs(y, x)
    return gamma2


@kernel
def shoulder_batch(K, E):
    """Both solutions of R1 R2 (E0 - O) = E for each elbow point E - O (k, 3) [m].

    ``K`` is the arm's record (:mod:`hiika.constants`); the axes are joints 1 and 2 at q = 0.
    Returns ``(q, cs, gamma2)``: q (k, 2, 2) [rad] with (q1, q2) of the branch gamma >= 0 in
    column 0 and gamma < 0 in column 1; cs (k, 2, 4) their cos q1, sin q1, cos q2, sin q2;
    gamma2 (k,) (negative: no solution, see :func:`sp2_about`).
    """
    arm = K[0]
    k = E.shape[0]
    q = np.empty((k, 2, 2))
    cs = np.empty((k, 2, 4))
    gamma2 = np.empty(k)
    for i in range(k):
        gamma2[i] = sp2_about(arm.hs, arm.ax, 0, 1, arm.pel, E[i, 0], E[i, 1], E[i, 2], q, cs, i)
    return q, cs, gamma2


@kernel
def axis_angle(K, i, p, q):
    """The angle about the arm's axis i (at q = 0) that turns p onto q (3,) each [rad]."""
    arm = K[0]
    y, x = sp1_args_about(arm.hs, arm.ax, i, p[0], p[1], p[2], q[0], q[1], q[2])
    return atan2(y, x)
