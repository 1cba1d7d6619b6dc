"""The joint path p(s) through the joint waypoints, and the chain rule q(t) = p(s(t)).

s is the cumulative joint-space chord length; p is a C4 quintic interpolating spline through
the (deduplicated) waypoints, stored as quintic Hermite pieces (value, first and second
derivative at each waypoint). Where a piece could leave the joint position limits (its
Bernstein coefficients, which bound it, leave them), that joint's knot derivatives are shrunk
towards zero; at zero the piece is the monotone quintic "smoothstep" between two in-limit
waypoints, so the path then provably stays inside. The path stays C2 throughout.
"""

from __future__ import annotations

from collections.abc import Callable
from math import comb

import numpy as np
from scipy.interpolate import CubicSpline, make_interp_spline

from planner.types import FloatArray, Limits, TimingError

DUPLICATE_TOLERANCE = 5e-10
"""Consecutive waypoints closer than this (max-abs joint difference) [rad] are merged; the
merged waypoint is then passed to within this distance, inside the 1e-9 rad waypoint accuracy."""

PathEvaluator = Callable[[FloatArray, int], FloatArray]
"""``evaluate(s, order)``: the path's ``order``-th derivative at ``s``, (n,) -> (n, dof)."""

class QuinticPath:
    """A C2 (C4 unless limited) piecewise quintic joint path p(s) through waypoints."""

    def __init__(self, s: FloatArray, q: FloatArray, d1: FloatArray, d2: FloatArray,
                 bounds: tuple[FloatArray, FloatArray] | None = None) -> None:
        """The path through knots q (k, dof) at s (k,) with knot derivatives d1, d2 (k, dof);
        ``bounds`` (q_min, q_max), each (dof,) [rad]: limits the path is proven to stay in,
        to which positions are clipped (only the power form's rounding, an ulp or so near a
        knot at a limit, can leave them), or None."""
        self.s, self.q = s, q
        self.bounds = bounds
        self.h = np.diff(s)
        self.set_derivatives(d1, d2)

    def set_derivatives(self, d1: FloatArray, d2: FloatArray) -> None:
        """Sets the knot derivatives, shapes (k, dof), and rebuilds the pieces."""
        self.d1, self.d2 = d1, d2
        h = self.h[:, None]
        q0, q1 = self.q[:-1], self.q[1:]
        # Quintic Hermite in tau = (s - s_i) / h: value, slope and curvature at both ends.
        a = q1 - (q0 + h * d1[:-1] + 0.5 * h**2 * d2[:-1])
        b = h * d1[1:] - (h * d1[:-1] + h**2 * d2[:-1])
        c = h**2 * (d2[1:] - d2[:-1])
        self.coef = np.stack(
            [q0, h * d1[:-1], 0.5 * h**2 * d2[:-1], 10 * a - 4 * b + 0.5 * c,
             -15 * a + 7 * b - c, 6 * a - 3 * b + 0.5 * c],
            axis=1,
        )  # (k - 1, 6 powers, dof)
        self._by_power = np.ascontiguousarray(self.coef.transpose(1, 2, 0))  # (6, dof, k - 1)

    def bernstein(self) -> FloatArray:
        """Returns the Bernstein coefficients of every piece, shape (k - 1, 6, dof)."""
        return np.einsum("ki,nid->nkd", _POWER_TO_BERNSTEIN, self.coef)

    def __call__(self, s: FloatArray, order: int = 0) -> FloatArray:
        """Returns the order-th derivative (0..3) at path parameters s, shape (n, dof)."""
        if order not in (0, 1, 2, 3):
            raise ValueError(f"order must be 0..3, got {order}")
        return self.derivatives(s, (order,))[0]

    def derivatives(self, s: FloatArray, orders: tuple[int, ...] = (1, 2, 3)) -> list[FloatArray]:
        """Returns the derivatives of the given orders (0..3) at path parameters s, each (n, dof).

        One piece lookup and one gather serve every order (the jerk stage needs orders 1-3 on
        grids of thousands of points). The arrays are transposed views of
        :meth:`derivatives_by_joint`.
        """
        return [x.T for x in self.derivatives_by_joint(s, orders)]

    def joint_derivatives(self, s: FloatArray, joints: np.ndarray) -> list[FloatArray]:
        """Returns derivatives 1-3 of joint ``joints[m]`` at ``s[m]``, each shape (m,)."""
        s = np.asarray(s, dtype=float)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.h.size - 1)
        inv_h = 1.0 / self.h[i]
        tau = (s - self.s[i]) * inv_h
        c1, c2, c3, c4, c5 = (self._by_power[p][joints, i] for p in range(1, 6))
        d1 = (c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5)))) * inv_h
        d2 = (2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5))) * inv_h**2
        d3 = (6 * c3 + tau * (24 * c4 + tau * 60 * c5)) * inv_h**3
        return [d1, d2, d3]

    def derivatives_by_joint(
        self, s: FloatArray, orders: tuple[int, ...] = (1, 2, 3)
    ) -> list[FloatArray]:
        """Returns the derivatives of the given orders (0..3) at s, each shape (dof, n).

        Joint-major: every arithmetic step then runs along n contiguous values (with the joint
        axis last, numpy's inner loops had length dof = 6, several times slower).
        """
        if any(order not in (0, 1, 2, 3) for order in orders):
            raise ValueError(f"orders must be 0..3, got {orders}")
        s = np.asarray(s, dtype=float)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.h.size - 1)
        inv_h = 1.0 / self.h[i]
        tau = (s - self.s[i]) * inv_h
        lowest = min(orders)
        c = [None] * lowest + [self._by_power[p].take(i, axis=1) for p in range(lowest, 6)]
        out = []
        for order in orders:
            # Horner in place: (d/dtau)^order of sum_p c_p tau^p, scaled by h^-order.
            factors = [_FALLING[order][p] for p in range(order, 6)]
            value = c[5] * factors[-1]
            for p in range(4, order - 1, -1):
                value *= tau
                value += c[p] * factors[p - order] if factors[p - order] != 1.0 else c[p]
            if order:
                value *= inv_h**order
            elif self.bounds is not None:
                np.clip(value, self.bounds[0][:, None], self.bounds[1][:, None], out=value)
            out.append(value)
        return out


_FALLING = [[float(np.prod(np.arange(p - order + 1, p + 1))) for p in range(6)]
            for order in range(4)]
"""_FALLING[order][p] = p! / (p - order)!: the factor of tau^(p - order) in the derivative."""

_POWER_TO_BERNSTEIN = np.array(
    [[comb(k, i) / comb(5, i) if i <= k else 0.0 for i in range(6)] for k in range(6)]
)


def dedupe(qs: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Returns the kept waypoints (k, dof) and, per input waypoint, its kept index (m,)."""
    if qs.shape[0] < 2 or np.all(np.max(np.abs(np.diff(qs, axis=0)), axis=1) > DUPLICATE_TOLERANCE):
        # No consecutive pair within the tolerance: the loop below would keep every waypoint
        # (each is compared with its predecessor, the last one kept).
        return qs, np.arange(qs.shape[0], dtype=np.int64)
    kept = [0]
    index = np.zeros(qs.shape[0], dtype=np.int64)
    for i in range(1, qs.shape[0]):
        if np.max(np.abs(qs[i] - qs[kept[-1]])) > DUPLICATE_TOLERANCE:
            kept.append(i)
        index[i] = len(kept) - 1
    return qs[kept], index


def build_path(
    q: FloatArray, limits: Limits, waypoint_index: Callable[[int], int]
) -> QuinticPath:
    """Returns the interpolating path through q (k >= 2, no duplicates) inside the limits.

    Raises:
        TimingError: stage "path" if a waypoint lies outside the position limits, or a
            piece cannot be kept inside them.
    """
    q_min, q_max = np.asarray(limits.q_min, float), np.asarray(limits.q_max, float)
    outside = np.nonzero(np.any((q < q_min) | (q > q_max), axis=1))[0]
    if outside.size:
        i = int(outside[0])
        raise TimingError(
            "path", f"waypoint {waypoint_index(i)} is outside the joint position limits",
            index=waypoint_index(i),
        )
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    if q.shape[0] >= 6:
        spline = make_interp_spline(s, q, k=5)
    else:
        spline = CubicSpline(s, q)
    d1, d2 = spline(s, 1), spline(s, 2)
    path = QuinticPath(s, q, d1, d2, (q_min, q_max))
    shrink = np.ones_like(q)
    slack = 1e-12  # rounding of the Bernstein transform on a piece that sits at a limit
    for _ in range(12):
        b = path.bernstein()
        bad = (b.max(axis=1) > q_max + slack) | (b.min(axis=1) < q_min - slack)  # (k-1, dof)
        if not bad.any():
            return path
        piece, joint = np.nonzero(bad)
        for knot in (piece, piece + 1):
            shrink[knot, joint] *= 0.25
        shrink[shrink < 1e-4] = 0.0
        path.set_derivatives(d1 * shrink, d2 * shrink)
    piece, joint = np.nonzero(bad)
    i = int(piece[0])
    raise TimingError(
        "path",
        f"joint {int(joint[0])} cannot be kept inside its position limits between waypoints "
        f"{waypoint_index(i)} and {waypoint_index(i + 1)}",
        index=waypoint_index(i),
    )


def path_derivatives(
    evaluate: PathEvaluator, s: FloatArray, orders: tuple[int, ...]
) -> list[FloatArray]:
    """Returns the path's derivatives of the given orders at s, each joint-major (dof, n).

    Uses the path's ``derivatives_by_joint(s, orders)`` when it has one (:class:`QuinticPath`
    does: one piece lookup for every order, arithmetic along contiguous rows).
    """
    by_joint = getattr(evaluate, "derivatives_by_joint", None)
    if by_joint is not None:
        return list(by_joint(s, orders))
    return [np.ascontiguousarray(evaluate(s, order).T) for order in orders]


def path_joint_derivatives(
    evaluate: PathEvaluator, s: FloatArray, points: np.ndarray, joints: np.ndarray
) -> list[FloatArray]:
    """Returns orders 1-3 of the path at s[points] for one joint each, each shape (m,).

    Uses the path's ``joint_derivatives(s, joints)`` when it has one (only the coefficients of
    the requested joints are read); otherwise evaluates every joint and picks.
    """
    single = getattr(evaluate, "joint_derivatives", None)
    if single is not None:
        return list(single(s[points], joints))
    return [x[joints, points] for x in path_derivatives(evaluate, s, (1, 2, 3))]


def joint_derivatives(
    evaluate: PathEvaluator, s: FloatArray, sd: FloatArray, sdd: FloatArray, sddd: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Returns q, qd, qdd, qddd, each shape (n, dof), of q(t) = p(s(t)) by the chain rule."""
    p0, p1, p2, p3 = path_derivatives(evaluate, s, (0, 1, 2, 3))
    qd = p1 * sd
    qdd = p1 * sdd + p2 * sd**2
    qddd = p1 * sddd + 3.0 * p2 * (sd * sdd) + p3 * sd**3
    return p0.T, qd.T, qdd.T, qddd.T
