"""Time parameterisation of a joint path: TOPP-RA, then a jerk-limited time law along the path.

Pipeline of :func:`time_parameterize` (qs: (m, 6) joint waypoints of one continuous path):

1. Drop consecutive near-duplicates: a waypoint within :data:`DUPLICATE_TOLERANCE` (max-abs
   joint difference) of the last kept one is merged into it and passed at the same time.
2. Geometry (:mod:`planner.joint_path`): s = cumulative joint-space chord length; a C4 quintic
   interpolating spline through the kept waypoints, held inside the position limits by
   Bernstein bounds.
3. TOPP-RA (:mod:`planner.topp`) at the full velocity and acceleration limits: the
   time-optimal reference duration, and the seed of the time law.
4. The time-law stage, by default :func:`planner.time_law.jerk_limited`: the seed law averaged
   over a window tau = a/j, then slowed down locally by a smooth time warp until every limit
   holds on a 1 kHz check grid that also contains every kink of the law and every waypoint.

With a :class:`planner.tool_limits.ToolConstraint` the tool's speed and acceleration limits
join the joint limits in both TOPP-RA (as a first-order bound and polygonal second-order
bounds) and the time-law stage's check grid (as limit ratios of the warp).

The trajectory is q(t) = p(s(t)): it stays exactly on the path, passes every waypoint, starts
and ends at rest, and its derivatives are analytic (:meth:`TimedPath.evaluate`).
:func:`approach_move` is the jerk-limited joint move to the path (Ruckig,
:mod:`planner.ruckig_move`) and :func:`concatenate` joins two timed paths.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner import topp
from planner.budget import DEFAULT_BUDGET, Budget, admit_output, admit_timing
from planner.joint_path import (
    DUPLICATE_TOLERANCE,
    QuinticPath,
    build_path,
    dedupe,
    joint_derivatives,
)
from planner.ruckig_move import check_position_limits, rest_to_rest, state_to_state
from planner.time_law import jerk_limited
from planner.tool_limits import TOPP_FRACTION, ToolConstraint
from planner.types import FloatArray, Limits, TimingError, check_deadline

TOPP_GRIDPOINTS = 300
"""Minimum number of TOPP-RA grid intervals; each waypoint interval is subdivided evenly."""

MAX_TOOL_DURATION = 1800.0
"""Longest time-optimal duration [s] a path with tool limits may have: the time law checks
1000 samples per second (about 1 MB of memory and 10 ms each), so a tool speed limit far
below what the path needs (0.1 mm/s over a metre) is refused rather than planned for
minutes."""

_Evaluator = Callable[[FloatArray], tuple[FloatArray, FloatArray, FloatArray, FloatArray]]


class PathTimeLaw(Protocol):
    """A time law s(t) along a joint path, from rest to rest, as a time-law stage returns it."""

    @property
    def duration(self) -> float:
        """The duration [s]."""

    @property
    def knot_times(self) -> FloatArray:
        """When the law reaches each knot of the path, shape (k,) [s]; 0 and the duration at
        the ends."""

    def __call__(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """s, ds/dt, d2s/dt2, d3s/dt3 at times t in [0, duration], each shape (n,)."""

    def time_at(self, s: FloatArray) -> FloatArray:
        """When the law first reaches each path parameter (non-decreasing), shape (m,) [s]."""


TimeLawStage = Callable[..., PathTimeLaw]
"""``stage(path, gridpoints, x, limits, deadline_check)``: the time law along ``path`` from
TOPP-RA's squared path speeds ``x`` at ``gridpoints`` (both (N + 1,)), within ``limits``;
``deadline_check()`` raises :class:`planner.DeadlineExceeded` (stage "jerk") once the
deadline has passed. Raises :class:`planner.TimingError` (stage "jerk") when it fails. With tool
limits it is called with the keyword ``tool=`` (a :class:`planner.tool_limits.ToolAlongPath`)
too, whose limits it must hold as well."""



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
        stage_times: Wall time [s] of the stages that made it: "toppra" (path geometry and
            TOPP-RA), "jerk" (the time-law stage), "approach" (a Ruckig move) and "output"
            (waypoint times and samples).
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


def _sample_times(duration: float, sample_period: float) -> FloatArray:
    """Returns 0, dt, 2 dt, ... and the exact end, strictly increasing, shape (n,)."""
    if duration <= 0.0:
        return np.zeros(1)
    n = int(np.ceil(duration / sample_period - 1e-9))
    return np.append(np.arange(n) * sample_period, duration)


def _at_rest(q: FloatArray, m: int, stages: tuple[str, ...]) -> TimedPath:
    """Returns the zero-length trajectory at q (6,), for m waypoints, 0 s in every stage."""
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
        stage_times=dict.fromkeys(stages, 0.0), _evaluator=evaluator,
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
    exact: ArrayLike | None = None,
    time_law: TimeLawStage = jerk_limited,
    tool: ToolConstraint | None = None,
    budget: Budget = DEFAULT_BUDGET,
) -> TimedPath:
    """Returns a jerk-limited trajectory along the joint path through qs, at rest at both ends.

    Args:
        qs: Joint waypoints of one continuous path, shape (m, 6) [rad], m >= 1, already
            unwrapped; consecutive duplicates are allowed (see :data:`DUPLICATE_TOLERANCE`).
        limits: Joint limits; velocity, acceleration and jerk limits hold at every instant,
            position limits everywhere along the path.
        sample_period: Output sample period [s].
        deadline: Absolute ``time.monotonic()`` after which to stop, or None: checked after
            TOPP-RA and in the time-law stage (the output samples are left to the caller's
            check).
        exact: Which waypoints the path must pass, shape (m,) (bool), or None for all. The
            first and last always are. The path is the interpolating spline through the exact
            ones only; the others are not passed (dense samples on a polygon force sharp,
            ringing corners, see benchmarks/bench_timing.py); the caller checks that the
            path stays close enough to them.
        time_law: The time-law stage, see :data:`TimeLawStage`; by default the jerk-limited
            law of :mod:`planner.time_law`.
        tool: Limits on the tool's speed and acceleration (its ``linear_speed`` per interval
            of qs, shape (m - 1,)), held by TOPP-RA and on the time law's check grid; None:
            none (the result is then the same as without the argument, bit for bit).
        budget: The most check-grid points and output samples (see :mod:`planner.budget`):
            checked after TOPP-RA, before the jerk stage's check grid is allocated, and
            before the output samples are.

    Returns:
        The trajectory; ``waypoint_times[i]`` is when ``qs[i]`` is passed (for a waypoint
        that is not exact, when the path is at the same fraction of chord length between
        the neighbouring exact ones). ``stage_times``: "toppra", "jerk", "output".

    Raises:
        TimingError: stage "path" (a waypoint or the path between two waypoints cannot be kept
            inside the position limits, or ``tool.linear_speed`` has the wrong shape),
            "toppra" (also: the tool limits make the path longer than
            :data:`MAX_TOOL_DURATION`) or "jerk" (the time-law stage).
        BudgetExceeded: the time-optimal duration asks for more check-grid points or output
            samples than ``budget`` allows, at :data:`planner.budget.DURATION_LOC` (the
            caller knows which request field drives it).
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
    if tool is not None and tool.linear_speed is not None and tool.linear_speed.shape != (m - 1,):
        raise TimingError("path", f"tool.linear_speed must have shape ({m - 1},), "
                                  f"got {tool.linear_speed.shape}")  # fmt: skip
    kept = np.flatnonzero(keep)
    q, index = dedupe(qs[kept])
    if q.shape[0] == 1:
        return _at_rest(q[0], m, ("toppra", "jerk", "output"))
    first_input = kept[np.searchsorted(index, np.arange(q.shape[0]))]
    path = build_path(q, limits, lambda k: int(first_input[k]))
    n_sub = max(1, int(np.ceil(TOPP_GRIDPOINTS / (q.shape[0] - 1))))
    grid = np.linspace(path.s[:-1], path.s[1:], n_sub + 1, axis=1)[:, :-1].ravel()
    grid = np.append(grid, path.s[-1])
    if tool is None:
        along = None
        x = topp.max_path_speed_squared(grid, path, limits.v_max, limits.a_max,
                                        deadline=deadline)  # fmt: skip
    else:
        along = tool.along(path, _waypoint_path_parameters(qs, keep, index, path))
        grid = _with_points(grid, along.boundaries())
        terms = along.terms(grid)
        x = topp.max_path_speed_squared(
            grid, path, limits.v_max, limits.a_max,
            x_max=along.x_max(grid, terms, TOPP_FRACTION),
            norm_bounds=tuple(along.norm_bounds(terms, TOPP_FRACTION)), deadline=deadline,
        )  # fmt: skip
    sd = np.sqrt(x)
    time_optimal = float(np.sum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:])))
    if tool is not None and not time_optimal <= MAX_TOOL_DURATION:
        raise TimingError("toppra", f"the tool limits make the path last {time_optimal:.4g} s, "
                                    f"more than {MAX_TOOL_DURATION:g} s")  # fmt: skip
    tau = float(np.max(np.asarray(limits.a_max) / np.asarray(limits.j_max)))
    admit_timing(time_optimal, tau, 2 * grid.size + path.s.size, sample_period, budget)
    t1 = time.perf_counter()
    check_deadline(deadline, "toppra")
    if along is None:
        law = time_law(path, grid, x, limits, lambda: check_deadline(deadline, "jerk"))
    else:
        law = time_law(path, grid, x, limits, lambda: check_deadline(deadline, "jerk"),
                       tool=along)  # fmt: skip
    t2 = time.perf_counter()

    def evaluator(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        return joint_derivatives(path, *law(t))

    admit_output(law.duration, sample_period, budget)
    waypoint_times = _waypoint_times(qs, keep, index, path, law)
    times, positions, velocities, accelerations, jerks = _sampled(
        evaluator, law.duration, sample_period
    )
    t3 = time.perf_counter()
    return TimedPath(
        times=times, positions=positions, velocities=velocities, accelerations=accelerations,
        jerks=jerks, waypoint_times=waypoint_times, duration=law.duration,
        time_optimal_duration=time_optimal,
        stage_times={"toppra": t1 - t0, "jerk": t2 - t1, "output": t3 - t2},
        _evaluator=evaluator,
    )


def _with_points(grid: FloatArray, points: FloatArray) -> FloatArray:
    """The gridpoints (N + 1,) with ``points`` inserted, except where one is within 1 % of the
    local spacing of a gridpoint already (a sliver of a stage would ill-condition TOPP-RA)."""
    if points.size == 0:
        return grid
    j = np.clip(np.searchsorted(grid, points), 1, grid.size - 1)
    spacing = grid[j] - grid[j - 1]
    gap = np.minimum(points - grid[j - 1], grid[j] - points)
    new = points[gap > 0.01 * spacing]
    return np.union1d(grid, new) if new.size else grid


def _dropped_parameters(
    qs: FloatArray, keep: np.ndarray, index: np.ndarray, path: QuinticPath
) -> tuple[NDArray[np.int64], FloatArray]:
    """The waypoints of qs (m, dof) that are not passed exactly, and their path parameters.

    ``keep`` (m,) marks the exact waypoints, ``index`` maps each exact one to its knot of
    ``path``; a dropped waypoint sits at its fraction of chord length between the exact
    neighbours, on the path between their knots.
    """
    kept = np.flatnonzero(keep)
    dropped = np.flatnonzero(~keep)
    if dropped.size == 0:
        return dropped, np.zeros(0)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(qs, axis=0), axis=1))])
    right = np.searchsorted(kept, dropped)
    a, b = kept[right - 1], kept[right]
    span = chord[b] - chord[a]
    frac = np.where(span > 0.0, (chord[dropped] - chord[a]) / np.where(span > 0, span, 1),
                    0.0)  # fmt: skip
    s_a, s_b = path.s[index[right - 1]], path.s[index[right]]
    return dropped, s_a + frac * (s_b - s_a)


def _waypoint_path_parameters(
    qs: FloatArray, keep: np.ndarray, index: np.ndarray, path: QuinticPath
) -> FloatArray:
    """The path parameter of each waypoint qs (m, dof), shape (m,), non-decreasing: an exact
    waypoint at its knot, the others as :func:`_dropped_parameters` places them."""
    s = np.empty(qs.shape[0])
    s[np.flatnonzero(keep)] = path.s[index]
    dropped, s_dropped = _dropped_parameters(qs, keep, index, path)
    s[dropped] = s_dropped
    return np.maximum.accumulate(s)


def _waypoint_times(
    qs: FloatArray, keep: np.ndarray, index: np.ndarray, path: QuinticPath, law: PathTimeLaw
) -> FloatArray:
    """When each waypoint qs (m, dof) is passed, shape (m,) [s]: an exact one at its knot's
    time, the others when the law reaches their path parameter (:func:`_dropped_parameters`)."""
    waypoint_times = np.empty(qs.shape[0])
    waypoint_times[np.flatnonzero(keep)] = law.knot_times[index]
    dropped, s_dropped = _dropped_parameters(qs, keep, index, path)
    if dropped.size:
        waypoint_times[dropped] = law.time_at(s_dropped)
    return waypoint_times


def approach_move(
    q_start: FloatArray,
    q_target: FloatArray,
    limits: Limits,
    *,
    sample_period: float = 0.004,
    start_velocity: FloatArray | None = None,
    start_acceleration: FloatArray | None = None,
    budget: Budget = DEFAULT_BUDGET,
) -> TimedPath:
    """Returns the time-optimal jerk-limited move from the start state to rest at q_target.

    From rest (no start velocity or acceleration, or zeros) it is the rest-to-rest move along
    the straight joint line. From a moving start it is Ruckig's time-synchronised
    state-to-state move (not on the line; needed even when the positions coincide), checked
    against the position limits, which Ruckig does not hold.

    Args:
        q_start, q_target: Joint positions, shape (6,) [rad].
        limits: Joint limits (the straight line between in-limit ends stays in limits).
        sample_period: Output sample period [s].
        start_velocity, start_acceleration: The start's joint velocities and accelerations,
            shape (6,) [rad/s, rad/s^2], within their limits (see
            :func:`planner.motion.check_start_state`); None: zero.
        budget: The most output samples (see :mod:`planner.budget`).

    Returns:
        The move; ``waypoint_times`` is [0, duration], the first sample is the start state.
        ``time_optimal_duration``: from rest, the velocity/acceleration-only optimum of the
        same line (a trapezoid, exact); from a moving start, Ruckig's own (jerk-limited,
        time-optimal) duration, as there is no line to time. ``stage_times``: "approach"
        (Ruckig and, from a moving start, the position check) and "output".

    Raises:
        TimingError: stage "ruckig" when Ruckig fails, or when a moving start is carried
            beyond a position limit (naming the joint).
        BudgetExceeded: the move needs more output samples than ``budget`` allows.
    """
    q_start = np.asarray(q_start, dtype=float)
    q_target = np.asarray(q_target, dtype=float)
    v_start = np.zeros_like(q_start) if start_velocity is None else np.asarray(
        start_velocity, dtype=float)  # fmt: skip
    a_start = np.zeros_like(q_start) if start_acceleration is None else np.asarray(
        start_acceleration, dtype=float)  # fmt: skip
    moving_start = bool(np.any(v_start != 0.0) or np.any(a_start != 0.0))
    delta = q_target - q_start
    if not moving_start and np.max(np.abs(delta)) <= DUPLICATE_TOLERANCE:
        return _at_rest(q_start, 2, ("approach", "output"))
    t0 = time.perf_counter()
    if moving_start:
        move = state_to_state(q_start, v_start, a_start, q_target, limits.v_max, limits.a_max,
                              limits.j_max)  # fmt: skip
        check_position_limits(move, limits.q_min, limits.q_max)
        optimal = move.duration
    else:
        move = rest_to_rest(q_start, q_target, limits.v_max, limits.a_max, limits.j_max)
        moving = np.abs(delta) > 0.0
        # The line sigma in [0, 1]: |sigma'| <= V, |sigma''| <= A; a trapezoid or a triangle.
        v_line = float(np.min(np.asarray(limits.v_max)[moving] / np.abs(delta[moving])))
        a_line = float(np.min(np.asarray(limits.a_max)[moving] / np.abs(delta[moving])))
        optimal = 1.0 / v_line + v_line / a_line if v_line**2 < a_line else 2.0 / np.sqrt(a_line)
    t1 = time.perf_counter()
    admit_output(move.duration, sample_period, budget)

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
        stage_times={"approach": t1 - t0, "output": t2 - t1},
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
            for key in dict.fromkeys([*a.stage_times, *b.stage_times])
        },
        _evaluator=evaluator,
    )
