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
loop in u. The search over these loops is compiled, one pose at a time (:mod:`hiika.roots`).

This module holds the coefficients of the functions for a batch (:class:`Coeffs`) and the
functions vectorised over poses (:func:`domain`, :func:`branch`) for the paper's Algorithm 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .core import Targets
from .robot import Robot
from .subproblems import cross, dot3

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

    a = property(lambda self: self.M[0:3])
    A = property(lambda self: self.M[3:6])
    B = property(lambda self: self.M[6:9])
    az = property(lambda self: self.M[9:12])
    Az = property(lambda self: self.M[12:15])
    Bz = property(lambda self: self.M[15:18])
    k = property(lambda self: self.M[18])
    K = property(lambda self: self.M[19])

    def take(self, idx: NDArray[np.int64]) -> Coeffs:
        """The coefficients of poses ``idx`` (gathered once, then broadcast)."""
        return Coeffs(np.take(self.M, idx, axis=1), self.d5)


def coefficients(robot: Robot, tg: Targets) -> Coeffs:
    """Coefficients of the level-2 functions for every pose of the batch."""
    g = robot.geometry
    h1, h2 = g.axis_dirs[0], g.axis_dirs[1]
    p = g.elbow - g.shoulder
    m_a = (p @ h2) * h2
    ms = (m_a, p - m_a, cross(h2, p))
    w, z = tg.w, tg.z
    M = np.empty((20, w.shape[0]))

    def affine(row: int, v: FloatArray, m: FloatArray) -> None:
        x0 = (m @ h1) * (v @ h1)
        M[row] = x0
        M[row + 1] = v @ m - x0
        M[row + 2] = -(v @ cross(m, h1))

    for j, m in enumerate(ms):
        affine(3 * j, w, m)
        affine(9 + 3 * j, z, m)
    M[18] = 0.5 * (g.d3**2 + dot3(w, w) - g.d5**2)
    M[19] = -dot3(w, z) - g.c56
    return Coeffs(M, g.d5)


def _col(x: FloatArray, like: FloatArray) -> FloatArray:
    return x[:, None] if like.ndim == 2 else x


def _ev_rows(M: FloatArray, m: int, c: FloatArray, s: FloatArray) -> FloatArray:
    """X0 + Xc cos q1 + Xs sin q1 for the first ``m`` coefficient triples X of M (20, k), at
    angles (k,) or (k, G): shape (m, k[, G]).

    Three whole-block operations instead of four per triple; the same arithmetic per element
    ((X0 + Xc c) + Xs s, addition being commutative), so the same rounding.
    """
    X = M[: 3 * m].reshape(m, 3, -1)
    if c.ndim == 2:
        X = X[..., None]
    out = X[:, 1] * c
    out += X[:, 0]
    out += X[:, 2] * s
    return out


def domain(cf: Coeffs, q1: FloatArray) -> FloatArray:
    """D(q1) = A^2 + B^2 - (k - a)^2 for gathered coefficients (k rows) at q1 (k,) or (k, G)."""
    c, s = np.cos(q1), np.sin(q1)
    a, A, B = _ev_rows(cf.M, 3, c, s)
    km = _col(cf.k, c) - a
    return A * A + B * B - km * km


def branch(
    cf: Coeffs, q1: FloatArray, sigma: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(cos q2, sin q2, g) on branch ``sigma`` for gathered coefficients at q1 (same shape)."""
    c, s = np.cos(q1), np.sin(q1)
    a, A, B, az, Az, Bz = _ev_rows(cf.M, 6, c, s)
    km = _col(cf.k, c) - a
    rho2 = A * A + B * B
    root = rho2 - km * km
    np.maximum(root, 0.0, out=root)
    np.sqrt(root, out=root)
    root *= sigma
    rho2[~(rho2 > 0)] = 1.0
    inv = np.divide(1.0, rho2, out=rho2)
    c2 = A * km - B * root
    c2 *= inv
    s2 = B * km + A * root
    s2 *= inv
    az += _col(cf.K, c)
    az += Az * c2
    az += Bz * s2
    az /= cf.d5
    return c2, s2, az
