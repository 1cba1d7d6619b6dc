"""Request and response models of the HTTP API (SI units: m, rad, s).

The plan request, and the pieces FK and IK requests share with it (poses, robot references,
joint vectors), are the planner's own schema (:mod:`planner.request`): the service and the
command line validate a request with the same models. The response models live here.

Every model is strict (no coercion: ``false`` is not a number, ``"1"`` is not a float), forbids
unknown fields, and rejects NaN and infinities, on input and on output alike.

Every property has a description, and every number's description gives its unit in brackets
(``[m]``, ``[rad/s]``, ``[s]``); a dimensionless number says ``[1]`` (tests/api/test_api_schema).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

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
    """A preset's DH table (modified convention, Craig), one value per joint."""

    convention: str = Field(description='The DH convention: always "modified (Craig)".')
    a: Vec6 = Field(description="Link lengths a_{i-1} [m].")
    alpha: Vec6 = Field(description="Link twists alpha_{i-1} [rad].")
    d: Vec6 = Field(description="Link offsets d_i [m].")
    theta_offset: Vec6 = Field(description="Joint angle offsets: theta_i = q_i + theta_offset_i "
                               "[rad].")  # fmt: skip


class RobotLimitsOut(ApiModel):
    """A preset's limits (SI), one per joint."""

    position: Annotated[list[Annotated[list[float], Field(min_length=2, max_length=2)]],
                        Field(min_length=6, max_length=6)] = Field(
        description="Position range [lo, hi] of each joint [rad]."
    )  # fmt: skip
    velocity: Vec6 = Field(description="Velocity limit of each joint [rad/s].")
    acceleration: Vec6 = Field(description="Acceleration limit of each joint [rad/s^2].")
    jerk: Vec6 = Field(description="Jerk limit of each joint [rad/s^3].")


class RobotInfo(ApiModel):
    """A robot preset: DH table, fixed frames, limits, home configuration."""

    name: str = Field(description="The preset's name, as the requests' `robot` and "
                      "GET /v1/robots/{name} take it.")  # fmt: skip
    description: str = Field(description="Free text: the arm, and the source of its values.")
    joint_names: list[str] = Field(
        description="The six joint names a plan's `joint_names` (and ROS trajectory) carry "
        "unless the request names its own."
    )
    dh: RobotDHOut = Field(description="The DH table (modified convention) [m, rad].")
    T_6_flange: Matrix4
    T_world_base: Matrix4
    T_flange_tool: Matrix4
    limits: RobotLimitsOut = Field(description="Joint limits [rad, rad/s, rad/s^2, rad/s^3].")
    home: Vec6 = Field(description="The home configuration [rad].")
    model: RobotModel | None = Field(
        description="This preset as an inline model: send it (edited, say with another tool on "
        "T_flange_tool or other limits) as a request's `robot`; it plans as the preset does. "
        "Null for a preset whose flange transform is no DH row."
    )


class RobotList(ApiModel):
    """All presets."""

    robots: list[RobotInfo] = Field(description="Every robot preset, by name.")


# ---------------------------------------------------------------------------------------- FK / IK
#: The description of an IK method field (the request's choice, echoed in the response).
IK_METHOD = ('The IK solver: "hiika" (exact, complete), "analytic" (closed form, the same '
             'solutions) or "paper" (Algorithm 1 as printed, approximate).')  # fmt: skip


#: A joint vector [rad], each value within hiika's own bound (``hiika.SEED_BOUND``, the bound of
#: a robot model's joint limits), so that the schema refuses what the solver would (a seed),
#: or what means nothing (FK of 1e308 rad), naming the joint (``["body", "seed", j]``).
JointVec6 = Annotated[
    list[Annotated[float, Field(ge=-SEED_BOUND, le=SEED_BOUND)]], Field(min_length=6, max_length=6)
]


class FKRequest(ApiModel):
    """Joint vectors in; tool poses out."""

    robot: RobotRef = "paper-arm"
    positions: Annotated[list[JointVec6], Field(min_length=1)] = Field(
        description=f"Joint vectors, each six values [rad] in [-{SEED_BOUND:g}, {SEED_BOUND:g}]."
    )


class FKResponse(ApiModel):
    """The tool pose in the world frame of each joint vector, in request order."""

    robot: str = Field(description="The robot: the preset's name, or the inline model's.")
    poses: list[Pose] = Field(
        description="The tool pose of each joint vector in the world frame [m], in request "
        "order."
    )


class IKRequest(ApiModel):
    """Poses in; every IK solution of each pose out."""

    robot: RobotRef = "paper-arm"
    poses: Annotated[list[Pose], Field(min_length=1)] = Field(
        description="Tool poses in the world frame [m] to solve, at least one."
    )
    method: IKMethod = Field(default="hiika", description=IK_METHOD)
    seed: JointVec6 | None = Field(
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

    slot: Annotated[int, Field(ge=0, le=7)] = Field(
        description="The branch slot 0..7 (bit 2: elbow, bit 1: shoulder, bit 0: wrist flip): "
        "the same slot is the same arm configuration from pose to pose."
    )
    branch: str = Field(
        description='The slot\'s bits by name, e.g. "elbow0-shoulder1-flip0".'
    )
    positions: Vec6 = Field(description="The joint vector [rad].")
    within_limits: bool = Field(
        description="Whether the joint vector lies within the robot's position limits."
    )
    position_error: Annotated[float, Field(ge=0)] = Field(
        description="Euclidean distance of the solution's tool point (FK) from the pose's "
        "position [m]."
    )
    orientation_error: Annotated[float, Field(ge=0)] = Field(
        description="Angle of the rotation between the solution's tool orientation (FK) and "
        "the pose's, the angle of R_fk^T R_pose [rad]."
    )
    singular: list[SingularName] = Field(
        description='The singular sets the solution lies on, empty for none: "shoulder" (axes 1 '
        'and 3 collinear, joints 1 and 3 coupled), "elbow" (axes 3 and 5 collinear, joints 3 '
        'and 5 coupled), "wrist" (the two elbow points merge, their slots coincide).'
    )


class IKPoseResult(ApiModel):
    """All solutions of one pose; ``reason`` says why when there is none."""

    index: int = Field(description="The pose's index in the request (0-based).")
    n_solutions: int = Field(
        description="Number of solutions, within the position limits or not."
    )
    n_within_limits: int = Field(description="How many of them lie within the position limits.")
    solutions: list[IKSolution] = Field(description="Every solution, by slot.")
    reason: str = Field(
        description='Why there is no solution, or why a branch is missing; "" when no branch '
        'is missing (method "paper" keeps what it accepts and reports none).'
    )


class IKResponse(ApiModel):
    """IK results in request order."""

    robot: str = Field(description="The robot: the preset's name, or the inline model's.")
    method: IKMethod = Field(description=IK_METHOD)
    results: list[IKPoseResult] = Field(description="One result per pose, in request order.")


# ---------------------------------------------------------------------------------------- plan
NonNegative = Annotated[float, Field(ge=0)]

#: The description of a sample's time (planner.document: times in whole nanoseconds).
SAMPLE_TIME = ("Time of the sample after the start [s], rounded to whole nanoseconds: 0, then "
               "every sample_period, the last at the exact end.")  # fmt: skip


class TrajectoryPoint(ApiModel):
    """One sample, shaped like trajectory_msgs/JointTrajectoryPoint (time in seconds)."""

    positions: Vec6 = Field(description="Joint positions [rad].")
    velocities: Vec6 = Field(description="Joint velocities [rad/s].")
    accelerations: Vec6 = Field(description="Joint accelerations [rad/s^2].")
    time_from_start: NonNegative = Field(description=SAMPLE_TIME)


class Utilisation(ApiModel):
    """Per joint, the largest |value| over the trajectory's samples (the approach move included)
    divided by the limit the plan obeyed (the robot's or the request's, times its scale factor);
    1 is at the limit."""

    velocity: list[NonNegative] = Field(
        description="Peak |velocity| / velocity limit of each joint [1]."
    )
    acceleration: list[NonNegative] = Field(
        description="Peak |acceleration| / acceleration limit of each joint [1]."
    )
    jerk: list[NonNegative] = Field(description="Peak |jerk| / jerk limit of each joint [1].")


def _stage(what: str) -> Any:
    """A stage's wall time: optional, not nullable (no default in the document)."""
    return Field(default=None, description=f"Wall time {what} [s].",
                 json_schema_extra=_no_default)  # fmt: skip


def _no_default(schema: dict[str, Any]) -> None:
    schema.pop("default", None)


class StageTimes(ApiModel):
    """Wall time of each stage of the plan [s], the keys of the stage metric
    (``hiika_plan_stage_seconds``); a plan reports every stage, 0 for one it skipped."""

    sampling: NonNegative = _stage("of the Cartesian sampling between the waypoints")
    ik: NonNegative = _stage("of the IK of every path sample (with the choice of the rotation "
                             "about the tool axis where it is free)")  # fmt: skip
    selection: NonNegative = _stage("of the branch selection (one solution per sample); 0 "
                                    "where the rotation about the tool axis is free: that "
                                    "choice selects the branches too, in the ik stage")  # fmt: skip
    precision: NonNegative = _stage("of the precision check: the bisections (their IK and "
                                    "selection included) and the check of the timed samples "
                                    "against the path")  # fmt: skip
    toppra: NonNegative = _stage("of the path geometry and TOPP-RA")
    jerk: NonNegative = _stage("of the jerk-limited time law")
    approach: NonNegative = _stage("of the Ruckig move from an off-path start (0: none)")
    output: NonNegative = _stage("of sampling the timed trajectory and building the result")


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

    stage_times: StageTimes = Field(description="Wall time of each stage of the plan [s].")
    utilisation: Utilisation = Field(
        description="Peak |value| / limit per joint, for velocity, acceleration, jerk [1]."
    )
    max_deviation_position: NonNegative = Field(
        description="Largest distance of the tool point (FK of the output samples on the path, "
        "the approach move excluded) from the sampled Cartesian path's straight step it lies "
        "on [m]; at most interpolation.precision."
    )
    max_deviation_rotation: NonNegative = Field(
        description="Largest angle between the tool orientation of the same samples and the "
        "path's orientation at the same fraction of its step [rad]; at most "
        "interpolation.precision_rotation."
    )
    duration: NonNegative = Field(
        description="Duration of the trajectory, the approach move included: the last "
        "sample's time [s], in whole nanoseconds."
    )
    time_optimal_duration: NonNegative = Field(
        description="The least duration of the same joint path (the approach move excluded) "
        "under the velocity and acceleration limits alone (and the tool limits, when given), "
        "from TOPP-RA, without the jerk limits [s]; 0 when the plan is only an approach move."
    )
    duration_ratio: NonNegative = Field(
        description="The path's duration (the approach move excluded) divided by "
        "time_optimal_duration [1]: the cost of the jerk limits, >= 1 up to the time law's "
        "discretisation; 1 when the plan is only an approach move."
    )
    path_samples: int = Field(
        description="Number of Cartesian path samples the IK solved, the precision check's "
        "bisections included."
    )
    warnings: list[str] = Field(
        description="Sentences for a person: path samples near a singularity (by waypoint), "
        "blend radii reduced or ignored."
    )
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

    service: str = Field(description="Version of the service (the hiika-planner package).")
    hiika: str = Field(description="Version of the inverse kinematics package, hiika.")
    planner: str = Field(description="Version of the trajectory planning package, planner.")
    toppra: str = Field(description="Version of TOPP-RA, the time-optimal path parameterisation.")
    ruckig: str = Field(description="Version of Ruckig, the jerk-limited motion generator.")


class PlanResult(ApiModel):
    """What every plan response holds besides the samples."""

    joint_names: Annotated[list[str], Field(min_length=6, max_length=6)] = Field(
        description="The joints the positions are for, in order: the request's `joint_names` "
        "when given, else the robot's."
    )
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
    diagnostics: PlanDiagnostics = Field(
        description="What the plan cost and how close it sits to the limits and the path."
    )
    versions: Versions = Field(description="Versions of the software that computed the plan.")


class PlanColumns(PlanResult):
    """A trajectory as column arrays: sample i is ``time_from_start[i]``, ``positions[i]``..."""

    layout: Literal["columns"] = Field(description='The layout: "columns", as requested.')
    time_from_start: Annotated[list[NonNegative], Field(min_length=1)] = Field(
        description="Sample times after the start [s], rounded to whole nanoseconds: 0, then "
        "every sample_period, the last at the exact end."
    )
    positions: Annotated[list[Vec6], Field(min_length=1)] = Field(
        description="Joint positions at each sample [rad]."
    )
    velocities: Annotated[list[Vec6], Field(min_length=1)] = Field(
        description="Joint velocities at each sample [rad/s]."
    )
    accelerations: Annotated[list[Vec6], Field(min_length=1)] = Field(
        description="Joint accelerations at each sample [rad/s^2]."
    )


class PlanPoints(PlanResult):
    """A trajectory as trajectory_msgs/JointTrajectory-shaped points."""

    layout: Literal["points"] = Field(description='The layout: "points", as requested.')
    points: Annotated[list[TrajectoryPoint], Field(min_length=1)] = Field(
        description="The samples, in time order [rad, rad/s, rad/s^2, s]."
    )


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

    header: RosHeader = Field(description="Stamp zero, no frame.")
    joint_names: Annotated[list[str], Field(min_length=6, max_length=6)] = Field(
        description="The joints the positions are for, in order: the request's `joint_names` "
        "when given, else the robot's."
    )
    points: Annotated[list[RosTrajectoryPoint], Field(min_length=1)] = Field(
        description="The samples, in time order [rad, rad/s, rad/s^2]."
    )


class PlanRos(PlanResult):
    """A trajectory as a ROS 2 trajectory_msgs/msg/JointTrajectory (``trajectory``), with the
    diagnostics and waypoint data beside it."""

    layout: Literal["ros"] = Field(description='The layout: "ros", as requested.')
    trajectory: JointTrajectoryMessage = Field(
        description="The message to publish as it is (e.g. through rosbridge) to a "
        "joint_trajectory_controller."
    )


PlanResponse = Annotated[PlanColumns | PlanPoints | PlanRos, Field(discriminator="layout")]
"""A planned, time-parameterised joint trajectory in the requested layout."""


# ---------------------------------------------------------------------------------------- examples
class ExampleInfo(ApiModel):
    """One shipped example request (``GET /v1/examples/{name}`` returns it)."""

    name: str = Field(description="Its name, as GET /v1/examples/{name} takes it.")
    summary: str = Field(description="One line about it, with its number of waypoints.")
    waypoints: int = Field(description="Number of waypoints of the request.")


class ExampleList(ApiModel):
    """The shipped example requests, by name."""

    examples: list[ExampleInfo] = Field(description="Every shipped example request.")


# ---------------------------------------------------------------------------------------- ops
class ErrorItem(ApiModel):
    """One thing wrong with a request, located like FastAPI's validation errors."""

    loc: list[str | int] = Field(
        description='Where: "body", "path", "header", "request" (the request head as a whole) '
        'or "server" first, then field names and '
        '0-based indices into it, e.g. ["body", "waypoints", 3]; a waypoint index is the '
        "request's."
    )
    type: str = Field(description='A machine-readable error type, e.g. "missing", '
                      '"quaternion_norm", "unreachable".')  # fmt: skip
    msg: str = Field(description="What is wrong, for a person.")


class Problem(ApiModel):
    """An RFC 9457 problem document, with the list of what went wrong."""

    type: str = Field(default="about:blank", description="A URI naming the problem type; "
                      '"about:blank" for a plain HTTP error.')  # fmt: skip
    title: str = Field(description='The HTTP status phrase, e.g. "Unprocessable Entity".')
    status: int = Field(description="The HTTP status code.")
    detail: str = Field(description="What went wrong, for a person.")
    instance: str = Field(default="", description="The path of the request that failed.")
    request_id: str = Field(
        default="", description="The request's id, as its X-Request-ID response header."
    )
    errors: list[ErrorItem] = Field(
        default=[], description="Each thing wrong, located like a validation error."
    )


class Health(ApiModel):
    """Liveness."""

    status: Literal["ok"] = Field(description='Always "ok": the service answers.')


class Readiness(ApiModel):
    """Readiness: the worker pool is warm and the service is not draining."""

    status: Literal["ready", "starting", "draining"] = Field(
        description='"ready" (starting and draining answer 503 with a problem).'
    )
    workers: int = Field(description="Worker processes configured (HIIKA_WORKERS).")
    workers_warm: int = Field(
        description="Worker processes running and warmed up (imports, compiled kernels)."
    )
    workers_alive: int = Field(
        description="Worker processes running now (warm or warming up); a dead one is "
        "replaced, so this dips below ``workers`` only for the seconds a replacement takes."
    )
    in_flight: int = Field(
        description="Requests holding an admission slot now (running or waiting for a worker)."
    )
    capacity: int = Field(
        description="Requests admitted at once (workers plus the queue limit); beyond it, 503."
    )
