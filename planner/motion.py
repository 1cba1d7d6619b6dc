"""The timed motion: a Ruckig approach move from the start (when it is off the path or moving),
then the joint path timed by TOPP-RA and the jerk-limited time law, sampled as one trajectory,
and the deviation of its samples from the Cartesian path."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hiika import Robot

from .budget import budget_of
from .precision import Deviation, SolvedPath, deviation
from .process import Start
from .timing import TimedPath, approach_move, concatenate, time_parameterize
from .tool_limits import ToolConstraint
from .types import FloatArray, InvalidRequest, Limits, PlanOptions

#: A start closer than this to the path's first configuration is that configuration (no approach
#: move) [rad].
START_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Motion:
    """The trajectory a plan returns, before its report.

    Attributes:
        full: The approach move (if any) followed by the timed path.
        timed: The timed path alone; None when the path is one sample (only an approach).
        offset: When the path starts, the approach move's duration [s].
        positions: ``full.positions`` with the first sample exactly the start, shape (n, 6)
            [rad].
        stage_times: Wall time [s] of "toppra", "jerk", "approach" and "output" (sampling and
            joining the parts).
    """

    full: TimedPath
    timed: TimedPath | None
    offset: float
    positions: FloatArray
    stage_times: dict[str, float]


def check_start_state(start: Start, limits: Limits) -> Start:
    """The start with its velocities and accelerations checked, as float64 arrays.

    Its positions are taken as they are (the caller checks them: shape (6,), finite, within
    the position limits).

    Args:
        start: The start state.
        limits: The effective limits (scaled by the options).

    Returns:
        The same start, each field a float64 array of shape (6,).

    Raises:
        InvalidRequest: at ``("start", "velocities")`` / ``("start", "accelerations")`` for
            a wrong shape, with the joint ``("start", "velocities", j)`` for a non-finite
            value or one beyond its limit (|v_j| > v_max_j, |a_j| > a_max_j), and at
            ``("start", "accelerations", j)`` for an acceleration that carries the velocity
            beyond its limit: a jerk-limited stop of acceleration a takes the velocity on to
            v + a |a| / (2 j_max), so no move from that start holds the velocity limit.
    """
    positions = np.asarray(start.positions, dtype=np.float64)
    arrays = {}
    for name, one, bound in (("velocities", "velocity", limits.v_max),
                             ("accelerations", "acceleration", limits.a_max)):  # fmt: skip
        value = getattr(start, name)
        try:
            a = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise InvalidRequest(("start", name), f"start {name} must be 6 numbers") from err
        if a.shape != (6,):
            raise InvalidRequest(("start", name),
                                 f"start {name} must have shape (6,), got {a.shape}")  # fmt: skip
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            j = int(bad[0])
            raise InvalidRequest(("start", name, j),
                                 f"start {name} of joint {j + 1} must be finite")  # fmt: skip
        bad = np.flatnonzero(np.abs(a) > bound)
        if bad.size:
            j = int(bad[0])
            raise InvalidRequest(
                ("start", name, j),
                f"start {one} of joint {j + 1} = {a[j]:.6g} is beyond its limit "
                f"{bound[j]:.6g}",
            )
        arrays[name] = a
    v, a = arrays["velocities"], arrays["accelerations"]
    # The velocity where the acceleration reaches zero at full jerk: Ruckig's test for a
    # start that must brake (brake.cpp, v_at_a_zero), written the same way.
    v_stop = v + (a * np.abs(a)) / (2 * np.asarray(limits.j_max, dtype=np.float64))
    bad = np.flatnonzero(np.abs(v_stop) > limits.v_max)
    if bad.size:
        j = int(bad[0])
        raise InvalidRequest(
            ("start", "accelerations", j),
            f"start acceleration of joint {j + 1} = {a[j]:.6g} with velocity {v[j]:.6g} "
            f"carries the velocity to {v_stop[j]:.6g}, beyond its limit {limits.v_max[j]:.6g}, "
            f"before the jerk limit {limits.j_max[j]:.6g} can stop it",
        )
    return Start(positions, v, a)


def approach_to(solved: SolvedPath, limits: Limits, start: Start | FloatArray | None,
                o: PlanOptions) -> TimedPath | None:  # fmt: skip
    """The jerk-limited joint move from the start to rest at the path's first configuration.

    Args:
        solved: The path and its selected joint vector per sample.
        limits: The effective limits.
        start: A start checked by :func:`check_start_state`, or positions (6,) [rad] at rest,
            or None.
        o: The sample period.

    Returns:
        The move, or None without a start or with one at rest on the path (within
        :data:`START_TOLERANCE`); a moving start always has one.

    Raises:
        TimingError: stage "ruckig", see :func:`planner.timing.approach_move`.
    """
    if start is None:
        return None
    s = start if isinstance(start, Start) else Start.at_rest(start)
    q0 = solved.selection.q[0]
    if not s.moving and np.max(np.abs(q0 - s.positions)) <= START_TOLERANCE:
        return None
    return approach_move(s.positions, q0, limits, sample_period=o.sample_period,
                         start_velocity=s.velocities, start_acceleration=s.accelerations,
                         budget=budget_of(o))  # fmt: skip


def time_motion(solved: SolvedPath, approach: TimedPath | None, limits: Limits,
                start: Start | FloatArray | None, o: PlanOptions, *,
                exact: NDArray[np.bool_] | None,
                tool: ToolConstraint | None = None) -> Motion:  # fmt: skip
    """Times the selected joint path and puts the approach move before it.

    Args:
        solved: The path and its selected joint vector per sample.
        approach: From :func:`approach_to`.
        limits: The effective limits.
        start: The request's start (a :class:`Start` or positions (6,) [rad]), or None; the
            first sample's positions are set to it exactly (its velocities and accelerations
            are the approach move's at 0, which are the start's).
        o: Sample period and deadline.
        exact: Which samples the timed path must pass (see ``time_parameterize``), None: all.
        tool: Limits on the tool's motion along the path (see :mod:`planner.tool_limits`).

    Raises:
        InvalidRequest: a path of one sample and no approach: nothing to plan.
        TimingError, DeadlineExceeded: from the timing stages.
    """
    stage_times = {} if approach is None else dict(approach.stage_times)
    if len(solved.path) == 1:
        if approach is None:
            raise InvalidRequest(
                ("waypoints",), "the start is the only waypoint's configuration: nothing to plan"
            )
        return Motion(approach, None, float(approach.duration),
                      _echo_start(approach.positions, start), stage_times)  # fmt: skip
    timed = time_parameterize(solved.selection.q, limits, sample_period=o.sample_period,
                              deadline=o.deadline, exact=exact, tool=tool,
                              budget=budget_of(o))  # fmt: skip
    for stage, seconds in timed.stage_times.items():
        stage_times[stage] = stage_times.get(stage, 0.0) + seconds
    t0 = time.perf_counter()
    full = timed if approach is None else concatenate(approach, timed)
    stage_times["output"] += time.perf_counter() - t0
    offset = float(full.duration - timed.duration)
    return Motion(full, timed, offset, _echo_start(full.positions, start), stage_times)


def _echo_start(positions: FloatArray, start: Start | FloatArray | None) -> FloatArray:
    """A copy of positions (n, 6) whose first row is the start's positions exactly."""
    qo = np.array(positions, dtype=np.float64)
    if isinstance(start, Start):
        start = np.asarray(start.positions, dtype=np.float64)
    if start is not None:
        # Ruckig starts at the start state; this removes any rounding so the echo is exact.
        assert np.max(np.abs(qo[0] - start)) < 1e-9
        qo[0] = start
    return qo


def verify(robot: Robot, solved: SolvedPath, motion: Motion) -> Deviation:
    """The deviation of the motion's samples on the path (from its start on) from the path."""
    ts = np.asarray(motion.full.times, dtype=np.float64)
    on_path = ts >= motion.offset - 1e-12
    if motion.timed is None or not on_path.any():
        return Deviation.none()
    step_times = motion.offset + np.asarray(motion.timed.waypoint_times)
    return deviation(robot, solved.path, ts[on_path], motion.positions[on_path], step_times)
