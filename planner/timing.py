"""Time parameterisation of a joint path: TOPP-RA, then a jerk-limited time law along the path.

Pipeline of :func:`time_parameterize` (qs: (m, 6) joint waypoints of one continuous path):

1. Drop consecutive near-duplicates: a waypoint within :data:`DUPLICATE_TOLERANCE` (max-abs
   joint difference) of the last kept one is merged into it and passed at the same time.
2. Geometry: s = cumulative joint-space chord length; a C4 quintic interpolating spline through
   the kept waypoints, stored as quintic Hermite pieces (value, first and second derivative
   at each waypoint). Where a piece could leave the joint position limits (its Bernstein
   coefficients, which bound it, leave them), that joint's knot derivatives are shrunk towards
   zero; at zero the piece is the monotone quintic "smoothstep" between two in-limit
   waypoints, so the path then provably stays inside. The path stays C2 throughout.
3. TOPP-RA (:mod:`planner.topp`) at the full velocity and acceleration limits: the
   time-optimal reference duration, and the seed of the time law.
4. Jerk limiting (:mod:`planner.jerk`): the seed law averaged over a window tau = a/j, then
   slowed down locally by a smooth time warp until every limit holds on a 1 kHz check grid that
   also contains every kink of the law and every waypoint.

The trajectory is q(t) = p(s(t)): it stays exactly on the path, passes every waypoint, starts
and ends at rest, and its derivatives are analytic (:meth:`TimedPath.evaluate`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from math import comb

import numpy as np
from scipy.interpolate import CubicSpline, make_interp_spline

from planner import jerk, topp
from planner.types import FloatArray, Limits, TimingError, check_deadline

DUPLICATE_TOLERANCE = 5e-10
"""Consecutive waypoints closer than this (max-abs joint difference) [rad] are merged; the
merged waypoint is then passed to within this distance, inside the 1e-9 rad waypoint accuracy."""

TOPP_GRIDPOINTS = 300
"""Minimum number of TOPP-RA grid intervals; each waypoint interval is subdivided evenly."""

_Evaluator = Callable[[FloatArray], tuple[FloatArray, FloatArray, FloatArray, FloatArray]]


@dataclass(frozen=True)
class TimedPath:
    """A timed joint trajectory, sampled at a fixed period and exactly evaluable.

    Attributes:
        times: Sample times, shape (n,) [s]; strictly increasing from 0 at ``sample_period``,
            the last sample at the exact end.
        positions, velocities, accelerations, jerks: Samples, each shape (n, 6)
            [rad, rad/s, rad/s^2, rad/s^3].
        waypoint_times: When each input waypoint is passed, shape (m,) [s].
        duration: Duration [s].
        time_optimal_duration: TOPP-RA's velocity/acceleration-only duration of the same
            geometric path at the full limits [s].
        stage_times: Wall time [s] of "toppra" (path geometry and TOPP-RA), "ruckig" (the jerk
            limiting stage) and "output" (waypoint times and samples).
    """

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    jerks: FloatArray
    waypoint_times: FloatArray
    duration: float
    time_optimal_duration: float
    stage_times: dict[str, float]
    _evaluator: _Evaluator = field(repr=False, compare=False)

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns the exact state at times t; at rest at the end points outside [0, duration].

        Args:
            t: Times, shape (k,) [s].

        Returns:
            q, qd, qdd, qddd, each shape (k, 6) [rad, rad/s, rad/s^2, rad/s^3].
        """
        return self._evaluator(np.atleast_1d(np.asarray(t, dtype=float)))


class _QuinticPath:
    """A C2 (C4 unless limited) piecewise quintic joint path p(s) through waypoints."""

    def __init__(self, s: FloatArray, q: FloatArray, d1: FloatArray, d2: FloatArray) -> None:
        self.s, self.q = s, q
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
            out.append(value)
        return out


_FALLING = [[float(np.prod(np.arange(p - order + 1, p + 1))) for p in range(6)]
            for order in range(4)]
"""_FALLING[order][p] = p! / (p - order)!: the factor of tau^(p - order) in the derivative."""

_POWER_TO_BERNSTEIN = np.array(
    [[comb(k, i) / comb(5, i) if i <= k else 0.0 for i in range(6)] for k in range(6)]
)


def _dedupe(qs: FloatArray) -> tuple[FloatArray, np.ndarray]:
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


def _build_path(
    q: FloatArray, limits: Limits, waypoint_index: Callable[[int], int]
) -> _QuinticPath:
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
    path = _QuinticPath(s, q, d1, d2)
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


def _sample_times(duration: float, sample_period: float) -> FloatArray:
    """Returns 0, dt, 2 dt, ... and the exact end, strictly increasing, shape (n,)."""
    if duration <= 0.0:
        return np.zeros(1)
    n = int(np.ceil(duration / sample_period - 1e-9))
    return np.append(np.arange(n) * sample_period, duration)


def _at_rest(q: FloatArray, m: int) -> TimedPath:
    """Returns the zero-length trajectory at q (6,), for m waypoints."""
    q = np.asarray(q, dtype=float)
    dof = q.shape[0]

    def evaluator(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        zeros = np.zeros((t.size, dof))
        return np.broadcast_to(q, (t.size, dof)).copy(), zeros, zeros.copy(), zeros.copy()

    zeros = np.zeros((1, dof))
    return TimedPath(
        times=np.zeros(1), positions=q[None, :].copy(), velocities=zeros,
        accelerations=zeros.copy(), jerks=zeros.copy(), waypoint_times=np.zeros(m),
        duration=0.0, time_optimal_duration=0.0,
        stage_times={"toppra": 0.0, "ruckig": 0.0, "output": 0.0}, _evaluator=evaluator,
    )


def _sampled(
    evaluator: _Evaluator, duration: float, sample_period: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    times = _sample_times(duration, sample_period)
    q, qd, qdd, qddd = (np.ascontiguousarray(x) for x in evaluator(times))
    return times, q, qd, qdd, qddd


def time_parameterize(
    qs: FloatArray,
    limits: Limits,
    *,
    sample_period: float = 0.004,
    deadline: float | None = None,
    exact: FloatArray | None = None,
) -> TimedPath:
    """Returns a jerk-limited trajectory along the joint path through qs, at rest at both ends.

    Args:
        qs: Joint waypoints of one continuous path, shape (m, 6) [rad], m >= 1, already
            unwrapped; consecutive duplicates are allowed (see :data:`DUPLICATE_TOLERANCE`).
        limits: Joint limits; velocity, acceleration and jerk limits hold at every instant,
            position limits everywhere along the path.
        sample_period: Output sample period [s].
        deadline: Absolute ``time.monotonic()`` after which to stop, or None: checked after
            TOPP-RA and in the jerk stage (the output samples are left to the caller's check).
        exact: Which waypoints the path must pass, shape (m,) (bool), or None for all. The
            first and last always are. The path is the interpolating spline through the exact
            ones only; the others are not passed (dense samples on a polygon force sharp,
            ringing corners, see benchmarks/bench_timing.py); the caller checks that the
            path stays close enough to them.

    Returns:
        The trajectory; ``waypoint_times[i]`` is when ``qs[i]`` is passed (for a waypoint
        that is not exact, when the path is at the same fraction of chord length between
        the neighbouring exact ones).

    Raises:
        TimingError: stage "path" (a waypoint or the path between two waypoints cannot be kept
            inside the position limits), "toppra" or "ruckig" (the jerk stage).
        DeadlineExceeded: stage "toppra" or "jerk", when ``deadline`` has passed.
    """
    qs = np.asarray(qs, dtype=float)
    if qs.ndim != 2 or qs.shape[0] < 1 or not np.all(np.isfinite(qs)):
        raise TimingError("path", f"waypoints must be a finite (m, dof) array, got {qs.shape}")
    t0 = time.perf_counter()
    m = qs.shape[0]
    keep = np.ones(m, dtype=bool) if exact is None else np.array(exact, dtype=bool)
    if keep.shape != (m,):
        raise TimingError("path", f"exact must have shape ({m},), got {keep.shape}")
    keep[0] = keep[-1] = True
    kept = np.flatnonzero(keep)
    q, index = _dedupe(qs[kept])
    if q.shape[0] == 1:
        return _at_rest(q[0], m)
    first_input = kept[np.searchsorted(index, np.arange(q.shape[0]))]
    path = _build_path(q, limits, lambda k: int(first_input[k]))
    n_sub = max(1, int(np.ceil(TOPP_GRIDPOINTS / (q.shape[0] - 1))))
    grid = np.linspace(path.s[:-1], path.s[1:], n_sub + 1, axis=1)[:, :-1].ravel()
    grid = np.append(grid, path.s[-1])
    x = topp.max_path_speed_squared(grid, path, limits.v_max, limits.a_max)
    sd = np.sqrt(x)
    time_optimal = float(np.sum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:])))
    t1 = time.perf_counter()
    check_deadline(deadline, "toppra")

    old_knot_times: list[FloatArray] = []

    def knot_check_times(law: jerk.BoxSmoothedLaw) -> FloatArray:
        old_knot_times.append(law.time_at(path.s))
        return old_knot_times[-1]

    result = jerk.jerk_limited_law(
        path, grid, x, limits.v_max, limits.a_max, limits.j_max,
        extra_check_times=knot_check_times,
        deadline_check=lambda: check_deadline(deadline, "jerk"),
    )
    t2 = time.perf_counter()
    law, warp = result.law, result.warp

    def evaluator(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        t_old = warp.old_time(t)
        return jerk.joint_derivatives(path, *jerk.warped_path_derivatives(law, warp, t_old))

    knot_times = warp.new_time(old_knot_times[-1])
    knot_times[0], knot_times[-1] = 0.0, warp.new_duration
    waypoint_times = np.empty(m)
    waypoint_times[kept] = knot_times[index]
    if kept.size < m:
        # A waypoint that is not passed: the time at its fraction of chord length between
        # the exact neighbours, on the path between their knots.
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(qs, axis=0), axis=1))])
        dropped = np.flatnonzero(~keep)
        right = np.searchsorted(kept, dropped)
        a, b = kept[right - 1], kept[right]
        span = chord[b] - chord[a]
        frac = np.where(span > 0.0, (chord[dropped] - chord[a]) / np.where(span > 0, span, 1),
                        0.0)
        s_a, s_b = path.s[index[right - 1]], path.s[index[right]]
        waypoint_times[dropped] = warp.new_time(law.time_at(s_a + frac * (s_b - s_a)))
    times, positions, velocities, accelerations, jerks = _sampled(
        evaluator, warp.new_duration, sample_period
    )
    t3 = time.perf_counter()
    return TimedPath(
        times=times, positions=positions, velocities=velocities, accelerations=accelerations,
        jerks=jerks, waypoint_times=waypoint_times, duration=warp.new_duration,
        time_optimal_duration=time_optimal,
        stage_times={"toppra": t1 - t0, "ruckig": t2 - t1, "output": t3 - t2},
        _evaluator=evaluator,
    )


def approach_move(
    q_start: FloatArray,
    q_target: FloatArray,
    limits: Limits,
    *,
    sample_period: float = 0.004,
) -> TimedPath:
    """Returns the time-optimal jerk-limited rest-to-rest move along the straight joint line.

    Args:
        q_start, q_target: Joint positions, shape (6,) [rad].
        limits: Joint limits (the straight line between in-limit ends stays in limits).
        sample_period: Output sample period [s].

    Returns:
        The move; ``waypoint_times`` is [0, duration]. ``time_optimal_duration`` is the
        velocity/acceleration-only optimum of the same line (a trapezoid, exact).

    Raises:
        TimingError: stage "ruckig" when Ruckig fails.
    """
    q_start = np.asarray(q_start, dtype=float)
    q_target = np.asarray(q_target, dtype=float)
    delta = q_target - q_start
    if np.max(np.abs(delta)) <= DUPLICATE_TOLERANCE:
        return _at_rest(q_start, 2)
    t0 = time.perf_counter()
    move = jerk.rest_to_rest(q_start, q_target, limits.v_max, limits.a_max, limits.j_max)
    t1 = time.perf_counter()
    moving = np.abs(delta) > 0.0
    # The line sigma in [0, 1]: |sigma'| <= V, |sigma''| <= A; a trapezoid or a triangle.
    v_line = float(np.min(np.asarray(limits.v_max)[moving] / np.abs(delta[moving])))
    a_line = float(np.min(np.asarray(limits.a_max)[moving] / np.abs(delta[moving])))
    optimal = 1.0 / v_line + v_line / a_line if v_line**2 < a_line else 2.0 / np.sqrt(a_line)

    def evaluator(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        return move.evaluate(t)

    times, positions, velocities, accelerations, jerks = _sampled(
        evaluator, move.duration, sample_period
    )
    t2 = time.perf_counter()
    return TimedPath(
        times=times, positions=positions, velocities=velocities, accelerations=accelerations,
        jerks=jerks, waypoint_times=np.array([0.0, move.duration]), duration=move.duration,
        time_optimal_duration=float(optimal),
        stage_times={"toppra": 0.0, "ruckig": t1 - t0, "output": t2 - t1},
        _evaluator=evaluator,
    )


def concatenate(a: TimedPath, b: TimedPath) -> TimedPath:
    """Returns a followed by b, b's times shifted by a's duration.

    Args:
        a, b: Trajectories; b must start where a ends (1e-9 rad), both at rest there.

    Returns:
        The joined trajectory, sampled anew at a's sample period (b's if a has one sample)
        from 0 to the exact end; waypoint times of a, then b's shifted; durations, reference
        durations and stage times added.

    Raises:
        TimingError: stage "concatenate" if b does not start where a ends.
    """
    gap = float(np.max(np.abs(a.positions[-1] - b.positions[0])))
    if gap > 1e-9:
        raise TimingError("concatenate", f"b starts {gap:.3g} rad away from the end of a")
    moving = max(np.max(np.abs(a.velocities[-1])), np.max(np.abs(b.velocities[0])),
                 np.max(np.abs(a.accelerations[-1])), np.max(np.abs(b.accelerations[0])))
    if moving > 1e-9:
        raise TimingError("concatenate", "a and b must both be at rest where they meet")
    offset = a.duration

    def evaluator(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        in_a = t <= offset
        out = [np.empty((t.size, a.positions.shape[1])) for _ in range(4)]
        for part, (trajectory, shift) in ((in_a, (a, 0.0)), (~in_a, (b, offset))):
            if part.any():
                for array, values in zip(out, trajectory.evaluate(t[part] - shift), strict=True):
                    array[part] = values
        return out[0], out[1], out[2], out[3]

    periods = [np.diff(x.times[:2]) for x in (a, b) if x.times.size > 2]
    period = float(periods[0][0]) if periods else 0.004
    duration = a.duration + b.duration
    times, positions, velocities, accelerations, jerks = _sampled(evaluator, duration, period)
    return TimedPath(
        times=times, positions=positions, velocities=velocities, accelerations=accelerations,
        jerks=jerks,
        waypoint_times=np.concatenate([a.waypoint_times, b.waypoint_times + offset]),
        duration=duration,
        time_optimal_duration=a.time_optimal_duration + b.time_optimal_duration,
        stage_times={
            key: a.stage_times.get(key, 0.0) + b.stage_times.get(key, 0.0)
            for key in ("toppra", "ruckig", "output")
        },
        _evaluator=evaluator,
    )
