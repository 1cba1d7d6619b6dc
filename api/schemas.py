"""Request and response models of the HTTP API (SI units: m, rad, s).

The plan request, and the pieces FK and IK requests share with it (poses, robot references,
joint vectors), are the planner's own schema (:mod:`planner.request`): the service and the
command line validate a request with the same models. The response models live here.

Every model is strict (no coercion: ``false`` is not a number, ``"1"`` is not a float), forbids
unknown fields, and rejects NaN and infinities, on input and on output alike.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from hiika import SEED_BOUND
from planner import (
    QUATERNION_NORM_TOLERANCE,
    BranchOptions,
    DHTable,
    DocumentModel,
    Flange,
    IKMethod,
    Interpolation,
    Matrix4,
    Orientation,
    OrientationTolerance,
    PlanLimits,
    PlanRequest,
    Pose,
    Position,
    RobotLimits,
    RobotModel,
    RobotRef,
    StartState,
    ToolLimitsModel,
    Vec6,
    Waypoint,
)

__all__ = [  # the request models, re-exported for the routes and the tests
    "QUATERNION_NORM_TOLERANCE", "BranchOptions", "DHTable", "Flange", "IKMethod",
    "Interpolation", "Orientation", "OrientationTolerance", "PlanLimits", "PlanRequest", "Pose",
    "Position", "RobotLimits", "RobotModel", "RobotRef", "StartState", "ToolLimitsModel",
    "Waypoint",
]  # fmt: skip


class ApiModel(DocumentModel):
    """Base of every response model: strict, closed, finite (the planner's document base)."""


class RobotDHOut(ApiModel):
    """A preset's DH table."""

    convention: str
    a: Vec6
    alpha: Vec6
    d: Vec6
    theta_offset: Vec6


class RobotLimitsOut(ApiModel):
    """A preset's limits (SI)."""

    position: Annotated[list[Annotated[list[float], Field(min_length=2, max_length=2)]],
                        Field(min_length=6, max_length=6)]  # fmt: skip
    velocity: Vec6
    acceleration: Vec6
    jerk: Vec6


class RobotInfo(ApiModel):
    """A robot preset: DH table, fixed frames, limits, home configuration."""

    name: str
    description: str
    joint_names: list[str]
    dh: RobotDHOut
    T_6_flange: Matrix4
    T_world_base: Matrix4
    T_flange_tool: Matrix4
    limits: RobotLimitsOut
    home: Vec6


class RobotList(ApiModel):
    """All presets."""

    robots: list[RobotInfo]


# ---------------------------------------------------------------------------------------- FK / IK
class FKRequest(ApiModel):
    """Joint vectors in; tool poses out."""

    robot: RobotRef = "paper-arm"
    positions: Annotated[list[Vec6], Field(min_length=1)] = Field(
        description="Joint vectors, each six values [rad]."
    )


class FKResponse(ApiModel):
    """The tool pose in the world frame of each joint vector, in request order."""

    robot: str
    poses: list[Pose]


#: Largest seed magnitude per joint [rad] is hiika's own bound (``hiika.SEED_BOUND``, the bound of
#: a robot model's joint limits), so that the schema refuses what the solver would, naming the
#: joint (``["body", "seed", j]``).
SeedVec6 = Annotated[
    list[Annotated[float, Field(ge=-SEED_BOUND, le=SEED_BOUND)]], Field(min_length=6, max_length=6)
]


class IKRequest(ApiModel):
    """Poses in; every IK solution of each pose out."""

    robot: RobotRef = "paper-arm"
    poses: Annotated[list[Pose], Field(min_length=1)]
    method: IKMethod = "hiika"
    seed: SeedVec6 | None = Field(
        default=None,
        description="A joint vector [rad] near the wanted solutions (for example the previous "
        "point of a path), each joint within +-1000 rad: HIIKA's first estimate of joint 1, "
        "the choice among a solution's 2*pi-equivalents within the limits (the nearest to the "
        "seed) and of the free joint at a singularity (the value within the limits nearest "
        "it). It never changes which solutions are within the limits.",
    )


SingularName = Literal["shoulder", "elbow", "wrist"]


class IKSolution(ApiModel):
    """One IK solution: its branch slot, joint vector and checks."""

    slot: Annotated[int, Field(ge=0, le=7)]
    branch: str
    positions: Vec6
    within_limits: bool
    position_error: Annotated[float, Field(ge=0)]
    orientation_error: Annotated[float, Field(ge=0)]
    singular: list[SingularName]


class IKPoseResult(ApiModel):
    """All solutions of one pose; ``reason`` says why when there is none."""

    index: int
    n_solutions: int
    n_within_limits: int
    solutions: list[IKSolution]
    reason: str


class IKResponse(ApiModel):
    """IK results in request order."""

    robot: str
    method: IKMethod
    results: list[IKPoseResult]


# ---------------------------------------------------------------------------------------- plan
NonNegative = Annotated[float, Field(ge=0)]


class TrajectoryPoint(ApiModel):
    """One sample, shaped like trajectory_msgs/JointTrajectoryPoint (time in seconds)."""

    positions: Vec6
    velocities: Vec6
    accelerations: Vec6
    time_from_start: NonNegative


class Utilisation(ApiModel):
    """Peak |value| / limit per joint."""

    velocity: list[NonNegative]
    acceleration: list[NonNegative]
    jerk: list[NonNegative]


LimitedBy = Literal["velocity", "acceleration", "jerk", "linear_acceleration", "angular_speed",
                    "angular_acceleration", "blend"]


class SegmentSpeedOut(ApiModel):
    """The tool speed reached on one segment, and what held it below the request."""

    segment: Annotated[int, Field(ge=0)] = Field(
        description="The segment, from waypoint `segment` to `segment + 1`."
    )
    requested: NonNegative | None = Field(
        description="The requested tool speed limit [m/s] (the segment's speed or "
        "tool_limits.linear_speed, the smaller); null: none requested."
    )
    reached: NonNegative = Field(description="The largest tool point speed on the segment [m/s].")
    limited_by: LimitedBy | None = Field(
        description="What kept the speed below 99 % of the request: a joint's velocity, "
        "acceleration or jerk limit, a tool limit, or a segment that is all blend; null: "
        "reached, or nothing requested."
    )
    joint: Annotated[int, Field(ge=0, le=5)] | None = Field(
        description="The joint (0-based) whose limit it is; null for a tool limit."
    )


class BlendOut(ApiModel):
    """A blended corner."""

    waypoint: Annotated[int, Field(ge=0)] = Field(description="The waypoint whose corner it is.")
    requested: NonNegative = Field(description="The requested blend radius [m].")
    radius: NonNegative = Field(
        description="The radius used [m]: the requested one, or less where half of a "
        "neighbouring segment is shorter (with a warning)."
    )
    deviation: NonNegative = Field(description="Distance of the path from the waypoint [m].")


class ToolLimitsOut(ApiModel):
    """The limits on the tool's motion the plan obeyed; null: none."""

    linear_speed: NonNegative | None = Field(description="Tool point speed limit [m/s].")
    angular_speed: NonNegative | None = Field(description="Tool angular speed limit [rad/s].")
    linear_acceleration: NonNegative | None = Field(
        description="Tool point acceleration limit [m/s^2]."
    )
    angular_acceleration: NonNegative | None = Field(
        description="Tool angular acceleration limit [rad/s^2]."
    )


class PlanDiagnostics(ApiModel):
    """What the plan cost and how close it sits to the limits."""

    stage_times: dict[str, NonNegative]
    utilisation: Utilisation
    max_deviation_position: NonNegative
    max_deviation_rotation: NonNegative
    duration: NonNegative
    time_optimal_duration: NonNegative
    duration_ratio: NonNegative
    path_samples: int
    warnings: list[str]
    segment_speeds: list[SegmentSpeedOut] = Field(
        description="Per segment, the tool speed requested and reached [m/s], and what "
        "limited it."
    )
    blends: list[BlendOut] = Field(description="Per blended corner, radius and deviation [m].")
    tool_limits: ToolLimitsOut = Field(
        description="The tool limits obeyed [m/s, rad/s, m/s^2, rad/s^2]."
    )


class Versions(ApiModel):
    """Versions of the service and of the libraries that computed the answer."""

    service: str
    hiika: str
    planner: str
    toppra: str
    ruckig: str


class PlanResult(ApiModel):
    """What every plan response holds besides the samples."""

    joint_names: Annotated[list[str], Field(min_length=6, max_length=6)]
    waypoint_times: list[NonNegative] = Field(description="When each waypoint is passed [s].")
    waypoint_positions: list[Vec6] = Field(description="Joint vector at each waypoint [rad].")
    branches: list[Annotated[int, Field(ge=0, le=7)]] = Field(
        description="The IK branch slot chosen at each waypoint (see /v1/ik)."
    )
    start: Vec6 = Field(description="The configuration the trajectory starts from [rad].")
    tool_speed: list[NonNegative] = Field(
        description="The tool point's linear speed at each output sample [m/s] (one per "
        "sample; empty when not measured)."
    )
    waypoint_rotations: list[float] = Field(
        description="The rotation about the tool's z axis chosen at each waypoint, relative to "
        "the requested orientation [rad] (0 where fixed; empty when not given)."
    )
    blend_deviations: list[NonNegative] = Field(
        description="Distance of the planned path from each waypoint [m] (0 where passed "
        "exactly; empty when not given)."
    )
    diagnostics: PlanDiagnostics
    versions: Versions


class PlanColumns(PlanResult):
    """A trajectory as column arrays: sample i is ``time_from_start[i]``, ``positions[i]``..."""

    layout: Literal["columns"]
    time_from_start: Annotated[list[NonNegative], Field(min_length=1)]
    positions: Annotated[list[Vec6], Field(min_length=1)]
    velocities: Annotated[list[Vec6], Field(min_length=1)]
    accelerations: Annotated[list[Vec6], Field(min_length=1)]


class PlanPoints(PlanResult):
    """A trajectory as trajectory_msgs/JointTrajectory-shaped points."""

    layout: Literal["points"]
    points: Annotated[list[TrajectoryPoint], Field(min_length=1)]


class RosTime(ApiModel):
    """builtin_interfaces/msg/Time and /Duration: ``sec + nanosec * 1e-9`` [s]."""

    sec: Annotated[int, Field(ge=0, le=2**31 - 1)] = Field(description="Whole seconds [s].")
    nanosec: Annotated[int, Field(ge=0, le=999_999_999)] = Field(
        description="Nanoseconds past ``sec`` [ns], in [0, 1e9)."
    )


class RosHeader(ApiModel):
    """std_msgs/msg/Header: stamp 0 (a controller starts the trajectory on receipt), no frame."""

    stamp: RosTime = Field(description="Start time; zero: start when received.")
    frame_id: Literal[""] = Field(description="Empty: joint space has no frame.")


class RosTrajectoryPoint(ApiModel):
    """trajectory_msgs/msg/JointTrajectoryPoint."""

    positions: Vec6 = Field(description="Joint positions [rad].")
    velocities: Vec6 = Field(description="Joint velocities [rad/s].")
    accelerations: Vec6 = Field(description="Joint accelerations [rad/s^2].")
    effort: Annotated[list[float], Field(max_length=0)] = Field(
        description="Empty: the plan computes no efforts [N m]."
    )
    time_from_start: RosTime = Field(
        description="Time of the sample after the start, in whole nanoseconds."
    )


class JointTrajectoryMessage(ApiModel):
    """trajectory_msgs/msg/JointTrajectory (ROS 2) in JSON, as rosbridge carries it."""

    header: RosHeader
    joint_names: Annotated[list[str], Field(min_length=6, max_length=6)] = Field(
        description="The joints the positions are for, in order."
    )
    points: Annotated[list[RosTrajectoryPoint], Field(min_length=1)]


class PlanRos(PlanResult):
    """A trajectory as a ROS 2 trajectory_msgs/msg/JointTrajectory (``trajectory``), with the
    diagnostics and waypoint data beside it."""

    layout: Literal["ros"]
    trajectory: JointTrajectoryMessage = Field(
        description="The message to publish as it is (e.g. through rosbridge) to a "
        "joint_trajectory_controller."
    )


PlanResponse = Annotated[PlanColumns | PlanPoints | PlanRos, Field(discriminator="layout")]
"""A planned, time-parameterised joint trajectory in the requested layout."""


# ---------------------------------------------------------------------------------------- examples
class ExampleInfo(ApiModel):
    """One shipped example request (``GET /v1/examples/{name}`` returns it)."""

    name: str
    summary: str
    waypoints: int


class ExampleList(ApiModel):
    """The shipped example requests, by name."""

    examples: list[ExampleInfo]


# ---------------------------------------------------------------------------------------- ops
class ErrorItem(ApiModel):
    """One thing wrong with a request, located like FastAPI's validation errors."""

    loc: list[str | int]
    type: str
    msg: str


class Problem(ApiModel):
    """An RFC 9457 problem document, with the list of what went wrong."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    instance: str = ""
    request_id: str = ""
    errors: list[ErrorItem] = []


class Health(ApiModel):
    """Liveness."""

    status: Literal["ok"]


class Readiness(ApiModel):
    """Readiness: the worker pool is warm and the service is not draining."""

    status: Literal["ready", "starting", "draining"]
    workers: int
    workers_warm: int
    workers_alive: int = Field(
        description="Worker processes running now (warm or warming up); a dead one is "
        "replaced, so this dips below ``workers`` only for the seconds a replacement takes."
    )
    in_flight: int
    capacity: int
