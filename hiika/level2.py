"""HIIKA level 2: the 1-D search over joint 1 in which joints 2-6 follow analytically.

For a given q1 the elbow point is E = O + R1(q1) R2(q2) p (p = E0 - O). The wrist distance
|E - W| = d5 is linear in (cos q2, sin q2):  A cos q2 + B sin q2 = k - a,  with a, A, B affine in
(cos q1, sin q1). It has two q2 branches (sigma = +-1), real where
D(q1) = A^2 + B^2 - (k - a)^2 >= 0.
The remaining condition, axis 5 at its fixed angle to axis 6, is the signed residual

    g(q1) = ((E - W) . z6 - c56) / d5,

a root of which is an exact solution (the paper's eqs. (3)-(7) in general form). Inside a domain
interval [l, r] the two branches meet at square-root branch points; the substitution
q1 = l + (r - l)(1 - cos u) / 2 with sigma = sign(sin u) turns the pair into one smooth periodic
loop in u. The search over these loops is :mod:`hiika.level2_search`.

This module holds the equations: their coefficients for a batch (:class:`Coeffs`), the compiled
functions of one pose (:func:`branch_one`, :func:`domain_one`, ...) and their batch for the
paper's Algorithm 1 (:func:`branches`), and the Newton polish of a root on (q1, q2)
(:func:`polish_one`, :func:`polish_q12`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .elementary import atan2, cos_sin, helper, kernel, wrap_angle
from .robot import Robot
from .subproblems import rot_about
from .targets import Targets

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Coeffs:
    """Affine-in-(cos q1, sin q1) coefficients of n poses, stored as one array.

    Attributes:
        M: Rows (X0, Xc, Xs) of a, A, B, az, Az, Bz, then k and K = -(w . z) - c56: shape
            (20, n), so that gathering the poses of a bracket set is a single ``take`` and every
            row stays contiguous.
        d5: The wrist link length [m].
    """

    M: FloatArray
    d5: float

def coefficients(robot: Robot, tg: Targets) -> Coeffs:
    """Coefficients of the level-2 functions for every pose of the batch, (20, n) in a Coeffs."""
    M = coefficients_batch(robot.constants, np.ascontiguousarray(tg.w), np.ascontiguousarray(tg.z))
    return Coeffs(M, float(robot.geometry.d5))


def branches(
    cf: Coeffs, rows: NDArray[np.int64], q1: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """D(q1) and (cos q2, sin q2) on both branches, for poses ``rows`` (k,) at q1 (k,) [rad].

    Returns:
        ``(D, c2, s2)``: D (k,) [m^4] (the branches are real where D >= 0); c2, s2 (2, k), row 0
        for sigma = +1, row 1 for sigma = -1.
    """
    return branches_batch(cf.M, cf.d5, np.ascontiguousarray(rows, dtype=np.int64),
                          np.ascontiguousarray(q1, dtype=np.float64))


@helper
def branch_one(m, d5, q1, sigma):
    """(cos q2, sin q2, g) on branch sigma at q1 for one pose's coefficients m (20,)."""
    c, s = cos_sin(q1)
    a = (m[1] * c + m[0]) + m[2] * s
    A = (m[4] * c + m[3]) + m[5] * s
    B = (m[7] * c + m[6]) + m[8] * s
    az = (m[10] * c + m[9]) + m[11] * s
    Az = (m[13] * c + m[12]) + m[14] * s
    Bz = (m[16] * c + m[15]) + m[17] * s
    km = m[18] - a
    rho2 = A * A + B * B
    root = rho2 - km * km
    if not (root >= 0.0 or root != root):
        root = 0.0
    root = math.sqrt(root) * sigma
    if not rho2 > 0.0:
        rho2 = 1.0
    inv = 1.0 / rho2
    c2 = (A * km - B * root) * inv
    s2 = (B * km + A * root) * inv
    return c2, s2, (((az + m[19]) + Az * c2) + Bz * s2) / d5


@helper
def domain_one(m, scale, q1):
    """D(q1) / scale."""
    c, s = cos_sin(q1)
    a = (m[1] * c + m[0]) + m[2] * s
    A = (m[4] * c + m[3]) + m[5] * s
    B = (m[7] * c + m[6]) + m[8] * s
    km = m[18] - a
    return (A * A + B * B - km * km) / scale


@helper
def other_branch_one(m, d5, q1, q2_axis):
    """(cos q2, sin q2, g) at q1 on the q2 branch farther from ``q2_axis`` (ties: sigma = +1).

    For a pose with an elbow point on axis 1 (at q2 = ``q2_axis``), where every q1 solves the
    level-2 equation on the other branch and the roots of g on this one are wanted.
    """
    c2a, s2a, ga = branch_one(m, d5, q1, 1.0)
    c2b, s2b, gb = branch_one(m, d5, q1, -1.0)
    if abs(wrap_angle(atan2(s2a, c2a) - q2_axis)) >= abs(wrap_angle(atan2(s2b, c2b) - q2_axis)):
        return c2a, s2a, ga
    return c2b, s2b, gb


@helper
def domain_slope(m, q1):
    """dD/dq1 (unscaled)."""
    c, s = math.cos(q1), math.sin(q1)
    a = (m[1] * c + m[0]) + m[2] * s
    A = (m[4] * c + m[3]) + m[5] * s
    B = (m[7] * c + m[6]) + m[8] * s
    km = m[18] - a
    da, dA, dB = m[2] * c - m[1] * s, m[5] * c - m[4] * s, m[8] * c - m[7] * s
    return 2.0 * ((A * dA + B * dB) + km * da)


@helper
def elbow_point(arm, c1, s1, c2, s2):
    """E - O = R1 R2 (E0 - O) for the arm's record ``arm`` and cos, sin of q1 and q2 [m]."""
    hs, ax, pel = arm.hs, arm.ax, arm.pel
    b0, b1, b2 = rot_about(hs, ax, 1, c2, s2, pel[0], pel[1], pel[2])
    return rot_about(hs, ax, 0, c1, s1, b0, b1, b2)


@helper
def coefficients_one(arm, w, z, m):
    """The level-2 coefficients of one pose into ``m`` (20,) (a column of :class:`Coeffs`).

    ``arm`` is the arm's record (:mod:`hiika.constants`), ``w`` = W - O and ``z`` axis 6, (3,).
    """
    h, cm, cmh, cmx, d3, d5 = arm.h, arm.cm, arm.cmh, arm.cmx, arm.d3, arm.d5
    for j in range(3):
        for v, row in ((w, 3 * j), (z, 9 + 3 * j)):
            vh = v[0] * h[0, 0] + v[1] * h[0, 1] + v[2] * h[0, 2]
            x0 = cmh[j] * vh
            m[row] = x0
            m[row + 1] = (v[0] * cm[j, 0] + v[1] * cm[j, 1] + v[2] * cm[j, 2]) - x0
            m[row + 2] = -(v[0] * cmx[j, 0] + v[1] * cmx[j, 1] + v[2] * cmx[j, 2])
    ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    m[18] = 0.5 * (d3 * d3 + ww - d5 * d5)
    m[19] = -(w[0] * z[0] + w[1] * z[1] + w[2] * z[2]) - arm.c56


@kernel
def coefficients_batch(K, w, z):
    """:func:`coefficients_one` for every pose: w = W - O and z axis 6 (n, 3) -> M (20, n)."""
    arm = K[0]
    n = w.shape[0]
    M = np.empty((20, n))
    m = np.empty(20)
    for i in range(n):
        coefficients_one(arm, w[i], z[i], m)
        for r in range(20):
            M[r, i] = m[r]
    return M


@kernel
def branches_batch(M, d5, rows, q1):
    """D(q1) and both branches' (cos q2, sin q2) for poses ``rows`` of M (20, n) (see branches)."""
    k = rows.shape[0]
    D = np.empty(k)
    c2 = np.empty((2, k))
    s2 = np.empty((2, k))
    m = np.empty(20)
    for i in range(k):
        for r in range(20):
            m[r] = M[r, rows[i]]
        D[i] = domain_one(m, 1.0, q1[i])
        c2[0, i], s2[0, i], _ = branch_one(m, d5, q1[i], 1.0)
        c2[1, i], s2[1, i], _ = branch_one(m, d5, q1[i], -1.0)
    return D, c2, s2


@helper
def polish_one(arm, w, z, k, kz, q1, q2, tol):
    """Guarded Newton steps on (q1, q2) for E . w = k, E . z = kz (see :func:`polish_q12`).

    Returns ``(q1, q2, |residual|)``.
    """
    hs, ax = arm.hs, arm.ax
    E0, E1, E2 = elbow_point(arm, math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2))
    f1 = E0 * w[0] + E1 * w[1] + E2 * w[2] - k
    f2 = E0 * z[0] + E1 * z[1] + E2 * z[2] - kz
    fn = math.hypot(f1, f2)
    for _ in range(3):
        if not fn > tol:
            break
        c1, s1 = math.cos(q1), math.sin(q1)
        h0 = hs[0]
        d10 = h0[1] * E2 - h0[2] * E1
        d11 = h0[2] * E0 - h0[0] * E2
        d12 = h0[0] * E1 - h0[1] * E0
        a0, a1, a2 = rot_about(hs, ax, 0, c1, s1, hs[1, 0], hs[1, 1], hs[1, 2])
        d20 = a1 * E2 - a2 * E1
        d21 = a2 * E0 - a0 * E2
        d22 = a0 * E1 - a1 * E0
        j11 = d10 * w[0] + d11 * w[1] + d12 * w[2]
        j12 = d20 * w[0] + d21 * w[1] + d22 * w[2]
        j21 = d10 * z[0] + d11 * z[1] + d12 * z[2]
        j22 = d20 * z[0] + d21 * z[1] + d22 * z[2]
        det = j11 * j22 - j12 * j21
        if not abs(det) > 1e-300:
            break
        dq1 = (j22 * f1 - j12 * f2) / det
        dq2 = (j11 * f2 - j21 * f1) / det
        if not (abs(dq1) < 1e-5 and abs(dq2) < 1e-5):
            break  # only the last digits: the root is already located
        n1, n2 = q1 - dq1, q2 - dq2
        F0, F1, F2 = elbow_point(arm, math.cos(n1), math.sin(n1), math.cos(n2), math.sin(n2))
        g1 = F0 * w[0] + F1 * w[1] + F2 * w[2] - k
        g2 = F0 * z[0] + F1 * z[1] + F2 * z[2] - kz
        gn = math.hypot(g1, g2)
        if not gn < fn:
            break
        q1, q2, E0, E1, E2, f1, f2, fn = n1, n2, F0, F1, F2, g1, g2, gn
    return q1, q2, fn


def polish_q12(
    robot: Robot, tg: Targets, idx: NDArray[np.int64], q1: FloatArray, q2: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Newton steps on (q1, q2) for the two elbow conditions, kept only where they help.

    The conditions: E . w = k (so |E - W| = d5) and (E - W) . z = c56. A root of the 1-D residual
    can carry the rounding of sqrt(D) into q2 when the pose is near a branch point (the arm near
    full stretch); these steps (:func:`polish_one`) bring both residuals to rounding level.
    Shapes (k,) [rad], ``idx`` the pose of each candidate.

    Returns:
        ``(q1, q2, residual)``, the last a relative size of the two conditions' residual (k,).
    """
    return polish_batch(robot.constants, np.ascontiguousarray(tg.w), np.ascontiguousarray(tg.z),
                        np.ascontiguousarray(idx, dtype=np.int64),
                        np.ascontiguousarray(q1, dtype=np.float64),
                        np.ascontiguousarray(q2, dtype=np.float64))


@kernel
def polish_batch(K, w, z, idx, q1, q2):
    """:func:`polish_one` for each candidate (pose ``idx``): ``(q1, q2, residual)`` (k,) each."""
    arm = K[0]
    d3, d5 = arm.d3, arm.d5
    scale = d3 + d5
    tol = 1e-15 * scale * scale
    k = idx.shape[0]
    o1, o2, res = np.empty(k), np.empty(k), np.empty(k)
    for i in range(k):
        wi, zi = w[idx[i]], z[idx[i]]
        # k and kz as in coefficients_one: M[18] and -M[19].
        kk = 0.5 * (d3 * d3 + (wi[0] * wi[0] + wi[1] * wi[1] + wi[2] * wi[2]) - d5 * d5)
        kz = (wi[0] * zi[0] + wi[1] * zi[1] + wi[2] * zi[2]) + arm.c56
        o1[i], o2[i], fn = polish_one(arm, wi, zi, kk, kz, q1[i], q2[i], tol)
        res[i] = fn / (scale * scale)
    return o1, o2, res
