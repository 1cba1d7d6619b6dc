"""plan = sample -> IK -> select -> refine -> time -> jerk-limit -> verify -> report.

A Cartesian tool path (request waypoints) becomes a time-parameterised joint trajectory; each
stage is a function of the previous stages' values (see :func:`plan`):

1. Sampling (:func:`planner.path.sample_path`): straight lines / slerps between the waypoints.
2. IK (:func:`planner.ik_along_path.solve_along_path`): every sample in one batch, singular
   samples again seeded by their regular neighbours.
3. Selection (:func:`planner.ik_along_path.select_branches`): one candidate per sample
   (Descartes' ladder DP).
4. Refinement (:func:`planner.precision.refine`): MoveIt's midpoint precision check, bisecting.
5. Timing (:func:`planner.motion.time_motion`): TOPP-RA and the jerk-limited time law along the
   joint path (:func:`planner.timing.time_parameterize`), after a Ruckig approach move when the
   start is off the path.
6. Verification (:func:`planner.motion.verify`): the FK of the samples against the Cartesian
   path; beyond the precision the path is timed again through every sample, then bisected
   where it strays and timed again.
7. Report (:func:`planner.diagnostics.diagnostics`): utilisation, deviation, warnings.

Every error index is the request's waypoint index, never an internal sample index.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from typing import ParamSpec, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from hiika import Robot, forward_kinematics

from .budget import DURATION_LOC, BudgetExceeded, admit_path, budget_of, duration_loc, relocated
from .diagnostics import diagnostics, process_report
from .ik_along_path import select_branches, solve_along_path
from .motion import Motion, approach_to, check_start_state, time_motion, verify
from .path import SampledPath, check_waypoints, sample_path
from .precision import MAX_BISECTIONS, Deviation, SolvedPath, bisect, raise_off_path, refine
from .process import Process, Start
from .redundancy import resolve_roll, sample_tolerance
from .request import check_options
from .tool_limits import ToolConstraint
from .types import (
    FloatArray,
    InvalidRequest,
    Limits,
    PlanOptions,
    Trajectory,
    check_deadline,
)

#: The stages of :attr:`Diagnostics.stage_times`, in pipeline order: "precision" is the
#: bisection (its IK and selection included) and the check of the timed samples, "jerk" the
#: jerk-limited time law, "approach" the Ruckig move from an off-path start.
STAGES = ("sampling", "ik", "selection", "precision", "toppra", "jerk", "approach", "output")

_P = ParamSpec("_P")
_R = TypeVar("_R")


class _Stages:
    """Wall time per stage, and the deadline check each stage makes when its work is done."""

    def __init__(self, deadline: float | None) -> None:
        self.deadline = deadline
        self.times = dict.fromkeys(STAGES, 0.0)

    def run(self, stage: str, fn: Callable[_P, _R], *args: _P.args, **kwargs: _P.kwargs) -> _R:
        """``fn(*args, **kwargs)``, timed as ``stage``; then the deadline check naming it."""
        out = self.timed(stage, fn, *args, **kwargs)
        check_deadline(self.deadline, stage)
        return out

    def timed(self, stage: str, fn: Callable[_P, _R], *args: _P.args, **kwargs: _P.kwargs) -> _R:
        """``fn(*args, **kwargs)``, timed as ``stage``, for a function that checks the deadline
        itself (between its rounds)."""
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        self.times[stage] += time.perf_counter() - t0
        return out

    def add(self, stage_times: dict[str, float]) -> None:
        """Adds wall times measured inside a stage's function (the timing stages')."""
        for stage, seconds in stage_times.items():
            self.times[stage] += float(seconds)


@dataclass(frozen=True)
class _Request:
    """The checked request: effective limits, start (6,) [rad] or None, its state, waypoints
    (m, 4, 4) and the process settings per waypoint."""

    limits: Limits
    start: FloatArray | None
    waypoints: FloatArray
    process: Process
    start_state: Start | None
    given_limits: Limits | None = None


def _sample(robot: Robot, waypoints: ArrayLike, start: ArrayLike | Start | None,
            limits: Limits | None, o: PlanOptions,
            process: Process | None) -> tuple[_Request, SampledPath]:  # fmt: skip
    """The checked request and its sampled path (corners blended where the process says)."""
    lim = effective_limits(robot, limits, o)
    given = start if isinstance(start, Start) else None
    q_start = _check_start(start.positions if isinstance(start, Start) else start, lim)
    state = None
    if q_start is not None:
        state = check_start_state(Start.at_rest(q_start) if given is None else
                                  Start(q_start, given.velocities, given.accelerations), lim)
    W = check_waypoints(waypoints)
    m = W.shape[0]
    if m < 2 and q_start is None:
        raise InvalidRequest(("waypoints",), f"at least 2 waypoints are needed (or 1 with a "
                                             f"start), got {m}")  # fmt: skip
    if m < 1:
        raise InvalidRequest(("waypoints",), "at least 1 waypoint is needed with a start")
    proc = (process or Process.exact(m)).check(m)
    # The request's cost, admitted before anything is sampled (planner.budget).
    admit_path(W, o, proc.blend_radius if proc.blended else None, budget_of(o))
    path = sample_path(W, max_step_translation=o.max_step_translation,
                       max_step_rotation=o.max_step_rotation, densify=o.densify,
                       blend_radius=proc.blend_radius if proc.blended else None,
                       deadline=o.deadline)  # fmt: skip
    if len(path) == 1 and m > 1 and q_start is None:
        raise InvalidRequest(("waypoints",), "all waypoints are the same pose: nothing to plan")
    return _Request(lim, q_start, W, proc, state, limits), path


def _solve(robot: Robot, path: SampledPath, req: _Request, o: PlanOptions,
           stages: _Stages) -> SolvedPath:  # fmt: skip
    """IK of every sample and one candidate per sample; where the rotation about the tool axis
    is free, it is chosen with the branch (:func:`planner.redundancy.resolve_roll`, timed as
    "ik": its batched IK is most of its work)."""
    if req.process.free_roll:
        tolerance = sample_tolerance(path, req.process.roll_tolerance)
        path, ik, sel = stages.run("ik", resolve_roll, robot, path, tolerance, req.limits,
                                   req.start, o)  # fmt: skip
    else:
        ik = stages.run("ik", solve_along_path, robot, path.poses, o.ik_method,
                        deadline=o.deadline)  # fmt: skip
        sel = stages.run("selection", select_branches, ik, req.limits, req.start, o, path)
    return SolvedPath.unrefined(path, ik, sel)


def plan(
    robot: Robot,
    waypoints: ArrayLike,
    *,
    start: ArrayLike | Start | None = None,
    options: PlanOptions = PlanOptions(),  # noqa: B008 (a frozen dataclass)
    limits: Limits | None = None,
    process: Process | None = None,
) -> Trajectory:
    """Plan a jerk-limited joint trajectory along a Cartesian tool path.

    Args:
        robot: The arm.
        waypoints: Tool poses ``T_world_tool``, shape (m, 4, 4) [m]; m >= 2, or m >= 1 with a
            start. The tool moves on straight lines (slerp in orientation) between them.
        start: Configuration the trajectory starts from, shape (6,) [rad], at rest; or a
            :class:`Start` with its velocities and accelerations. The first output
            point equals it exactly. When it is not the path's first configuration, an
            approach move (joint space, jerk-limited) leads to the path.
        options: Sampling, branch-selection and timing options.
        limits: Per-request limits replacing the robot's (position limits are intersected with
            the robot's); the options' scale factors apply on top.
        process: Blend radii, segment speeds, the roll tolerance about the tool axis and the
            tool limits (see :class:`Process`); None: every waypoint exact, no tool limits.

    Returns:
        The trajectory: samples every ``options.sample_period`` (the last at the exact end), the
        time, joint vector and IK branch slot of each request waypoint, diagnostics, the
        jerks at the samples, the evaluator of the exact state at any times, the approach
        move's duration and the effective :class:`Limits` (see :class:`Trajectory`).

    Raises:
        InvalidRequest: too few waypoints, malformed waypoints (naming the waypoint), limits
            <= 0, scale factors outside (0, 1], a start outside the joint limits; a
            :class:`planner.budget.BudgetExceeded` for a request whose path samples, check
            grid or output samples would exceed the options' budget, refused before the
            allocation, naming the field that drives it.
        UnreachableWaypoint: a waypoint (or the path just before it) without an IK solution
            within the limits, with the reason.
        Discontinuity: no continuous branch sequence, with the joint and the size of the jump,
            or a path that stays beyond the precision after every bisection.
        TimingError: TOPP-RA, the jerk-limited time law or Ruckig failed.
        DeadlineExceeded: ``options.deadline`` passed, with the stage it passed in.
    """
    o, stages = options, _Stages(options.deadline)
    req, path = stages.run("sampling", _sample, robot, waypoints, start, limits, o, process)
    solved = _solve(robot, path, req, o, stages)
    solved = stages.timed("precision", refine, robot, solved, req.limits, req.start, o)
    for round_ in range(MAX_BISECTIONS + 1):
        motion, off = _time_and_verify(robot, solved, req, o, stages)
        beyond = off.beyond(o)
        if not beyond.any():
            break
        if round_ == MAX_BISECTIONS:
            raise_off_path(solved, off, o)
        steps = np.unique(off.step[beyond])
        solved = stages.timed("precision", bisect, robot, solved, steps, req.limits, req.start, o)
        solved = stages.timed("precision", refine, robot, solved, req.limits, req.start, o)
    traj = stages.run("output", _output, robot, req, solved, motion, off)
    return replace(traj, diagnostics=replace(traj.diagnostics, stage_times=stages.times))


def _time_and_verify(robot: Robot, solved: SolvedPath, req: _Request, o: PlanOptions,
                     stages: _Stages) -> tuple[Motion, Deviation]:  # fmt: skip
    """Times the path through its exact samples; through every sample if that strays.

    The spline passes the request waypoints and the samples the precision check inserted
    (:attr:`SolvedPath.exact`); when its samples' FK leaves the precision, every sample is
    passed. Returns the motion and its samples' deviation, which the caller checks.
    """
    try:
        return _timed_and_verified(robot, solved, req, o, stages)
    except BudgetExceeded as err:  # the timing knows the duration; the plan, which field
        if err.loc != DURATION_LOC:
            raise
        own = Limits(robot.q_min, robot.q_max, robot.v_max, robot.a_max, robot.j_max)
        raise relocated(err, duration_loc(o, own, req.given_limits, req.process.limits_tool,
                                          err)) from None  # fmt: skip


def _timed_and_verified(robot: Robot, solved: SolvedPath, req: _Request, o: PlanOptions,
                        stages: _Stages) -> tuple[Motion, Deviation]:  # fmt: skip
    """:func:`_time_and_verify`'s work."""
    approach = approach_to(solved, req.limits, req.start_state, o)
    exact = solved.exact
    tool = _tool_constraint(robot, solved, req)
    motion = time_motion(solved, approach, req.limits, req.start_state, o, exact=exact, tool=tool)
    stages.add(motion.stage_times)
    off = stages.timed("precision", verify, robot, solved, motion)
    if off.beyond(o).any() and not exact.all():
        motion = time_motion(solved, approach, req.limits, req.start_state, o, exact=None,
                             tool=tool)  # fmt: skip
        stages.add(motion.stage_times)
        off = stages.timed("precision", verify, robot, solved, motion)
    return motion, off


def _tool_constraint(robot: Robot, solved: SolvedPath, req: _Request) -> ToolConstraint | None:
    """The request's tool speeds and limits along the sampled joint path, or None."""
    if not req.process.limits_tool:
        return None
    return ToolConstraint.from_process(partial(forward_kinematics, robot), req.process,
                                       solved.path.segment[:-1])  # fmt: skip


def _output(robot: Robot, req: _Request, solved: SolvedPath, motion: Motion,
            off: Deviation) -> Trajectory:  # fmt: skip
    """The trajectory as returned; its stage times are filled in by the caller."""
    full, path, sel = motion.full, solved.path, solved.selection
    if motion.timed is not None:
        waypoint_times = motion.offset + np.asarray(motion.timed.waypoint_times)[
            path.waypoint_samples]  # fmt: skip
    else:
        waypoint_times = np.full(req.waypoints.shape[0], float(full.duration))
    report = diagnostics(robot, solved, motion, off, req.limits, {})
    tool = process_report(robot, solved, motion, req.process, req.limits,
                          _tool_constraint(robot, solved, req))  # fmt: skip
    return Trajectory(
        times=np.asarray(full.times, dtype=np.float64),
        positions=motion.positions,
        velocities=np.asarray(full.velocities, dtype=np.float64),
        accelerations=np.asarray(full.accelerations, dtype=np.float64),
        waypoint_times=waypoint_times,
        branches=sel.slot[path.waypoint_samples].astype(np.int64),
        waypoint_positions=sel.q[path.waypoint_samples],
        joint_names=tuple(robot.joint_names),
        diagnostics=replace(report, segment_speeds=tool.segment_speeds, blends=path.blend_reports,
                            tool_limits=req.process.tool_limits,
                            warnings=report.warnings + path.blend_warnings),
        jerks=np.asarray(full.jerks, dtype=np.float64),
        evaluate=full.evaluate,
        approach_duration=float(motion.offset),
        limits=req.limits,
        tool_speeds=tool.tool_speeds,
        waypoint_rolls=tool.waypoint_rolls,
        blend_deviations=tool.blend_deviations,
    )


def effective_limits(robot: Robot, limits: Limits | None, options: PlanOptions) -> Limits:
    """The limits a plan obeys: the robot's (or the given ones), scaled by the options.

    Position limits are the intersection of the robot's and the given ones.

    Raises:
        InvalidRequest: a limit of the wrong shape, non-finite or <= 0 (``("limits",
            "velocity", 2)``, ...), empty position ranges, or an option the request schema
            would refuse (see :func:`planner.request.check_options`).
    """
    check_options(options)
    base = limits or Limits(robot.q_min, robot.q_max, robot.v_max, robot.a_max, robot.j_max)
    arrs = {}
    for name, key in (("q_min", "position"), ("q_max", "position"), ("v_max", "velocity"),
                      ("a_max", "acceleration"), ("j_max", "jerk")):  # fmt: skip
        a = np.asarray(getattr(base, name), dtype=np.float64)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise InvalidRequest(("limits", key), f"limits.{key} must be 6 finite numbers")
        if name in ("v_max", "a_max", "j_max"):
            bad = np.flatnonzero(a <= 0)
            if bad.size:
                j = int(bad[0])
                raise InvalidRequest(("limits", key, j),
                                     f"limits.{key}[{j}] must be > 0, got {a[j]:g}")  # fmt: skip
        arrs[name] = a
    q_min = np.maximum(arrs["q_min"], robot.q_min)
    q_max = np.minimum(arrs["q_max"], robot.q_max)
    bad = np.flatnonzero(q_min >= q_max)
    if bad.size:
        j = int(bad[0])
        raise InvalidRequest(("limits", "position", j), f"joint {j + 1}: empty position range")
    return Limits(
        q_min=q_min,
        q_max=q_max,
        v_max=arrs["v_max"] * options.velocity_scale,
        a_max=arrs["a_max"] * options.acceleration_scale,
        j_max=arrs["j_max"] * options.jerk_scale,
    )


def _check_start(start: ArrayLike | None, limits: Limits) -> FloatArray | None:
    if start is None:
        return None
    try:
        s = np.asarray(start, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidRequest(("start", "positions"), "start must be 6 numbers") from err
    if s.shape != (6,):
        raise InvalidRequest(("start", "positions"), f"start must have shape (6,), got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise InvalidRequest(("start", "positions"), "start must be finite")
    out = np.flatnonzero((s < limits.q_min - 1e-9) | (s > limits.q_max + 1e-9))
    if out.size:
        j = int(out[0])
        raise InvalidRequest(
            ("start", "positions", j),
            f"start joint {j + 1} = {s[j]:.6g} rad is outside its limits "
            f"[{limits.q_min[j]:.6g}, {limits.q_max[j]:.6g}]",
        )
    return s
