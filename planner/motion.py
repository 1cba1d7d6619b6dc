"""The timed motion: a Ruckig approach move from the start (when it is off the path), then the
joint path timed by TOPP-RA and the jerk-limited time law, sampled as one trajectory, and the
deviation of its samples from the Cartesian path."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hiika import Robot

from .precision import Deviation, SolvedPath, deviation
from .timing import TimedPath, approach_move, concatenate, time_parameterize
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


def approach_to(solved: SolvedPath, limits: Limits, start: FloatArray | None,
                o: PlanOptions) -> TimedPath | None:  # fmt: skip
    """The jerk-limited joint move from ``start`` (6,) [rad] to the path's first configuration;
    None without a start or with one on the path (within :data:`START_TOLERANCE`)."""
    q0 = solved.selection.q[0]
    if start is None or np.max(np.abs(q0 - start)) <= START_TOLERANCE:
        return None
    return approach_move(start, q0, limits, sample_period=o.sample_period)


def time_motion(solved: SolvedPath, approach: TimedPath | None, limits: Limits,
                start: FloatArray | None, o: PlanOptions, *,
                exact: NDArray[np.bool_] | None) -> Motion:  # fmt: skip
    """Times the selected joint path and puts the approach move before it.

    Args:
        solved: The path and its selected joint vector per sample.
        approach: From :func:`approach_to`.
        limits: The effective limits.
        start: The request's start (6,) [rad], or None; the first sample is set to it exactly.
        o: Sample period and deadline.
        exact: Which samples the timed path must pass (see ``time_parameterize``), None: all.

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
                              deadline=o.deadline, exact=exact)  # fmt: skip
    for stage, seconds in timed.stage_times.items():
        stage_times[stage] = stage_times.get(stage, 0.0) + seconds
    t0 = time.perf_counter()
    full = timed if approach is None else concatenate(approach, timed)
    stage_times["output"] += time.perf_counter() - t0
    offset = float(full.duration - timed.duration)
    return Motion(full, timed, offset, _echo_start(full.positions, start), stage_times)


def _echo_start(positions: FloatArray, start: FloatArray | None) -> FloatArray:
    """A copy of positions (n, 6) whose first row is ``start`` exactly."""
    qo = np.array(positions, dtype=np.float64)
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
