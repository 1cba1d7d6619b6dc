"""Values and errors of the planner: options in, trajectory out."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # step_costs and process import this module; the annotations need names
    from hiika import HiikaError

    from .process import BlendReport, SegmentSpeed, ToolLimits
    from .step_costs import Cost

FloatArray = NDArray[np.float64]


#: Where in the request document something is: keys and list indices from the top,
#: ``("waypoints", 3, "orientation")``, as in a pydantic validation error's ``loc``.
Loc = tuple[str | int, ...]

#: One thing wrong with a request: its location, a machine-friendly type, a sentence.
ErrorItem = tuple[Loc, str, str]


def format_loc(loc: Loc) -> str:
    """A location as text for a person: ``("waypoints", 3, "orientation")`` ->
    ``"waypoints[3].orientation"``.

    Only for messages: code passes the tuple itself, never this text.
    """
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "request"


class PlanningError(ValueError):
    """Base class of every error raised by :mod:`planner`.

    Attributes:
        index: The request's waypoint index the failure is attached to, or None.
        loc: Where in the request the fault lies (``("waypoints", 3)``, ``("start",
            "positions", 2)``, ``("limits", "velocity")``); ``()`` for none. Defaults to
            ``("waypoints", index)`` when only an index is given.
        reason: A short machine-friendly reason code.
        errors: Every fault, as ``(loc, type, msg)``: this one, or for a request the schema
            refused, all that it found.
    """

    def __init__(
        self,
        message: str,
        *,
        index: int | None = None,
        loc: Loc = (),
        reason: str = "planning_failed",
        errors: tuple[ErrorItem, ...] = (),
    ) -> None:
        loc = (loc,) if isinstance(loc, str) else tuple(loc)  # a bare key is a one-part location
        if not loc and index is not None:
            loc = ("waypoints", index)
        self.index, self.loc, self.reason = index, loc, reason
        self.errors: tuple[ErrorItem, ...] = errors or ((loc, reason, message),)
        super().__init__(message)

    @property
    def field(self) -> str | None:
        """The location as text for messages (``"waypoints[3].orientation"``), or None."""
        return format_loc(self.loc) if self.loc else None


class InvalidRequest(PlanningError):
    """The request itself is malformed (bad shapes, values, limits, start configuration).

    ``index`` is the waypoint index when the location lies inside ``waypoints``; ``errors``
    holds one fault for a check of the planner, all of them when the request schema
    (:mod:`planner.request`) refused the document (their pydantic types and messages).
    """

    def __init__(
        self,
        loc: Loc,
        message: str,
        *,
        index: int | None = None,
        errors: tuple[ErrorItem, ...] = (),
    ) -> None:
        loc = (loc,) if isinstance(loc, str) else tuple(loc)
        if index is None and len(loc) > 1 and loc[0] == "waypoints" and isinstance(loc[1], int):
            index = loc[1]
        super().__init__(message, index=index, loc=loc, reason="invalid_request", errors=errors)


class UnreachableWaypoint(PlanningError):
    """No exact IK solution (or none within the joint limits) for a waypoint or the path near it."""

    def __init__(self, index: int, detail: str, *, reason: str = "unreachable") -> None:
        self.detail = detail
        super().__init__(
            f"waypoint {index} is unreachable: {detail}", index=index, reason=reason,
        )


class Discontinuity(PlanningError):
    """No continuous, in-limit IK branch sequence exists between two waypoints."""

    def __init__(self, index: int, detail: str, *, joint: int | None = None,
                 jump: float | None = None) -> None:
        self.detail, self.joint, self.jump = detail, joint, jump
        super().__init__(
            f"no continuous joint path near waypoint {index}: {detail}", index=index,
            reason="discontinuity",
        )


class IKRefused(PlanningError):
    """hiika refused to solve the path's sample poses (a :class:`hiika.HiikaError`, kept as
    ``error`` and attached as the cause).

    Not a waypoint without a solution (that is :class:`UnreachableWaypoint`, found by branch
    selection): the waypoints were checked before sampling, so this is the IK rejecting the
    samples or seeds it was given; no waypoint is named.

    Attributes:
        error: hiika's error.
    """

    def __init__(self, error: HiikaError) -> None:
        self.error = error
        super().__init__(f"IK failed: {error}", reason="ik_failed")


class NonFiniteOutput(PlanningError):
    """A non-finite number in a trajectory's output document (:mod:`planner.document`).

    A bug of the planner, never the request's fault (the service answers 500): the value is
    never serialised. ``loc`` is the output field, ``("positions",)``, ``("diagnostics",
    "duration")``.
    """

    def __init__(self, loc: Loc) -> None:
        super().__init__(f"non-finite value in output field {format_loc(loc)}", loc=loc,
                         reason="non_finite_output")  # fmt: skip


class TimingError(PlanningError):
    """Timing failed; ``stage`` says where: "path" (the joint path cannot be kept inside the
    position limits), "toppra", "jerk" (the jerk-limited time law), "ruckig" (the approach move),
    "concatenate"; the cause is attached."""

    def __init__(self, stage: str, detail: str, *, index: int | None = None) -> None:
        self.stage, self.detail = stage, detail
        super().__init__(f"{stage} failed: {detail}", index=index, reason="timing_failed")


#: The stages of :func:`planner.plan` a deadline can pass in, in the order they run: path
#: sampling, IK along the path, branch selection, the precision check (MoveIt's midpoint check),
#: TOPP-RA (path geometry and the time-optimal law), the jerk stage, output (samples, diagnostics).
DEADLINE_STAGES = ("sampling", "ik", "selection", "precision", "toppra", "jerk", "output")


class DeadlineExceeded(PlanningError):
    """The planning deadline passed; planning stopped at the next check.

    Each stage checks the deadline where it ends (and between the rounds of its loops), so the
    stage named is the one that was running when the deadline passed (the first, "sampling",
    for a deadline already past when planning started).

    Attributes:
        stage: One of :data:`DEADLINE_STAGES`.
    """

    def __init__(self, stage: str) -> None:
        assert stage in DEADLINE_STAGES, stage  # our own call sites name the stage
        self.stage = stage
        super().__init__(f"the planning deadline passed during stage {stage!r}",
                         reason="deadline")  # fmt: skip


def check_deadline(deadline: float | None, stage: str) -> None:
    """Raises :class:`DeadlineExceeded` naming ``stage`` once ``time.monotonic()`` is past
    ``deadline`` (an absolute ``time.monotonic()``, or None for no deadline)."""
    if deadline is not None and time.monotonic() > deadline:
        raise DeadlineExceeded(stage)


@dataclass(frozen=True)
class Limits:
    """Per-joint limits used by the time parameterisation, each shape (6,).

    Attributes:
        q_min, q_max: Position limits [rad].
        v_max: Velocity limits [rad/s].
        a_max: Acceleration limits [rad/s^2].
        j_max: Jerk limits [rad/s^3].
    """

    q_min: FloatArray
    q_max: FloatArray
    v_max: FloatArray
    a_max: FloatArray
    j_max: FloatArray


@dataclass(frozen=True)
class PlanOptions:
    """Options of :func:`planner.plan`; SI units.

    Attributes:
        max_step_translation: Largest Cartesian step between path samples [m].
        max_step_rotation: Largest rotation step between path samples [rad].
        precision: Allowed deviation of the joint-space midpoint's FK from the Cartesian line
            [m]; a step beyond it is bisected (MoveIt's 2024 precision check).
        precision_rotation: The same for orientation [rad].
        densify: Interpolate between waypoints (False: take the waypoints as the path, for a path
            that is already dense).
        jump_threshold: Largest joint change allowed between neighbouring path samples [rad].
        cost: Branch-selection cost, one of :data:`planner.step_costs.COSTS`: "time"
            (max_j |dq_j| / v_max_j) or "l2" (weighted L2).
        weights: Per-joint weights of the "l2" cost, shape (6,).
        sample_period: Output sample period [s].
        velocity_scale, acceleration_scale, jerk_scale: Factors in (0, 1] applied to the limits.
        ik_method: "hiika" (default), "analytic" or "paper".
        deadline: Absolute ``time.monotonic()`` after which planning stops with
            :class:`DeadlineExceeded`, or None.
        max_samples: Most output samples a plan may have (see :mod:`planner.budget`).
        work_bytes: Memory a plan may use beyond the idle process [bytes]: bounds the path
            samples and the jerk stage's check grid, checked before they are allocated.
    """

    max_step_translation: float = 0.005
    max_step_rotation: float = 0.05
    precision: float = 1e-3
    precision_rotation: float = 0.01
    densify: bool = True
    jump_threshold: float = 0.5
    cost: Cost = "time"
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    sample_period: float = 0.004
    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0
    jerk_scale: float = 1.0
    ik_method: str = "hiika"
    deadline: float | None = None
    max_samples: int = 100_000
    work_bytes: int = 256 * 2**20


def _no_tool_limits() -> ToolLimits:
    # Imported here: planner.process imports this module.
    from .process import ToolLimits

    return ToolLimits()


@dataclass(frozen=True)
class Diagnostics:
    """What a plan cost and how close it sits to the limits.

    Attributes:
        stage_times: Wall time of each stage [s]: "sampling", "ik", "selection", "precision"
            (the bisections, their IK and selection included, and the check of the timed
            samples), "toppra", "jerk" (the jerk-limited time law), "approach" (Ruckig's move
            from an off-path start), "output".
        utilisation: Peak |value| / limit per joint for "velocity", "acceleration", "jerk",
            each shape (6,).
        max_deviation_position: Largest distance of the trajectory's tool from the Cartesian path
            [m], measured on the output samples.
        max_deviation_rotation: The same for orientation [rad].
        duration: Trajectory duration [s].
        time_optimal_duration: TOPP-RA's velocity/acceleration-only duration of the same path [s].
        duration_ratio: duration / time_optimal_duration (approach move excluded).
        path_samples: Number of Cartesian samples the IK solved.
        warnings: Human-readable warnings (near-singular samples, ...).
        segment_speeds: Per segment (request waypoint i to i + 1), the tool speed requested
            and reached [m/s], and what held it below the request (see
            :class:`planner.process.SegmentSpeed`); empty when nothing was measured.
        blends: Per blended corner, the radius requested and used and the path's deviation
            from the waypoint [m] (see :class:`planner.process.BlendReport`); empty when no
            corner is blended.
        tool_limits: The limits on the tool's motion the plan obeyed (none by default).
    """

    stage_times: dict[str, float]
    utilisation: dict[str, FloatArray]
    max_deviation_position: float
    max_deviation_rotation: float
    duration: float
    time_optimal_duration: float
    duration_ratio: float
    path_samples: int
    warnings: tuple[str, ...] = ()
    segment_speeds: tuple[SegmentSpeed, ...] = ()
    blends: tuple[BlendReport, ...] = ()
    tool_limits: ToolLimits = field(default_factory=_no_tool_limits)


@dataclass(frozen=True)
class Trajectory:
    """A time-parameterised joint trajectory sampled at a fixed period.

    Attributes:
        times: Sample times from the start, shape (n,) [s]; strictly increasing, the last sample
            at the exact end.
        positions, velocities, accelerations: Shape (n, 6) [rad, rad/s, rad/s^2].
        waypoint_times: When each request waypoint is passed, shape (m,) [s].
        branches: Chosen IK branch slot per request waypoint, shape (m,) (int).
        waypoint_positions: Joint vector at each request waypoint, shape (m, 6) [rad].
        joint_names: Six names.
        diagnostics: See :class:`Diagnostics`.
        jerks: Jerks at the sample times, shape (n, 6) [rad/s^3].
        evaluate: The exact state at any times: ``t`` of shape (k,) [s] -> ``(q, qd, qdd,
            qddd)``, each shape (k, 6) [rad, rad/s, rad/s^2, rad/s^3]; at rest at the end
            points outside ``[0, times[-1]]``.
        approach_duration: Duration of the approach move from an off-path start to the path
            [s]; 0 when the start is on the path or not given.
        limits: The limits the trajectory obeys: the robot's or the request's, intersected
            (positions) and scaled by the options (see :func:`planner.plan.effective_limits`).
        tool_speeds: The tool point's linear speed at each output sample, shape (n,) [m/s];
            empty when not measured.
        waypoint_rolls: The rotation about the tool's z axis chosen at each request waypoint,
            relative to the request's orientation, shape (m,) [rad] (0 where fixed); empty
            when not given.
        blend_deviations: Distance of the planned path from each request waypoint, shape
            (m,) [m] (0 where passed exactly); empty when not given.
    """

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    waypoint_times: FloatArray
    branches: NDArray[np.int64]
    waypoint_positions: FloatArray
    joint_names: tuple[str, ...]
    diagnostics: Diagnostics
    jerks: FloatArray
    evaluate: Callable[[FloatArray], tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = field(
        repr=False, compare=False
    )
    approach_duration: float
    limits: Limits
    tool_speeds: FloatArray = field(default_factory=lambda: np.zeros(0))
    waypoint_rolls: FloatArray = field(default_factory=lambda: np.zeros(0))
    blend_deviations: FloatArray = field(default_factory=lambda: np.zeros(0))
