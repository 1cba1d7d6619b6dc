"""Request and response models of the HTTP API (SI units: m, rad, s).

Every model is strict (no coercion: ``false`` is not a number, ``"1"`` is not a float), forbids
unknown fields, and rejects NaN and infinities, on input and on output alike.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from planner.selection import Cost, cost_descriptions

#: Largest allowed deviation of a quaternion's norm from 1 (CAM tools emit unnormalised ones).
QUATERNION_NORM_TOL = 1e-3


class ApiModel(BaseModel):
    """Base of every API model: strict, closed, finite."""

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)


Vec6 = Annotated[list[float], Field(min_length=6, max_length=6)]
"""Exactly six finite numbers, one per joint."""
PositiveVec6 = Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=6, max_length=6)]
Matrix4 = Annotated[
    list[Annotated[list[float], Field(min_length=4, max_length=4)]],
    Field(min_length=4, max_length=4),
]
Length = Annotated[float, Field(ge=-1000.0, le=1000.0)]
Angle = Annotated[float, Field(ge=-100.0, le=100.0)]


# ---------------------------------------------------------------------------------------- poses
class Position(ApiModel):
    """A point [m]."""

    x: Length
    y: Length
    z: Length


class Orientation(ApiModel):
    """A unit quaternion, scalar first by name; |norm - 1| must not exceed 1e-3."""

    w: Annotated[float, Field(ge=-1.01, le=1.01)]
    x: Annotated[float, Field(ge=-1.01, le=1.01)]
    y: Annotated[float, Field(ge=-1.01, le=1.01)]
    z: Annotated[float, Field(ge=-1.01, le=1.01)]

    @model_validator(mode="after")
    def _unit(self) -> Orientation:
        norm = math.sqrt(self.w**2 + self.x**2 + self.y**2 + self.z**2)
        if abs(norm - 1.0) > QUATERNION_NORM_TOL:
            raise PydanticCustomError(
                "quaternion_norm",
                "quaternion norm is {norm:.6g}; it must be within {tol:g} of 1 (it is not "
                "normalised for you)",
                {"norm": norm, "tol": QUATERNION_NORM_TOL},
            )
        return self


class Pose(ApiModel):
    """A tool pose: position [m] and orientation of the tool frame in the world frame."""

    position: Position
    orientation: Orientation


# ---------------------------------------------------------------------------------------- robots
class DHTable(ApiModel):
    """Modified (Craig) DH columns, each six values: a_{i-1} [m], alpha_{i-1} [rad], d_i [m],
    theta offset [rad]."""

    a: Annotated[list[Length], Field(min_length=6, max_length=6)]
    alpha: Annotated[list[Angle], Field(min_length=6, max_length=6)]
    d: Annotated[list[Length], Field(min_length=6, max_length=6)]
    theta_offset: Annotated[list[Angle], Field(min_length=6, max_length=6)] = [0.0] * 6


class Flange(ApiModel):
    """The fixed DH row from frame 6 to the flange: a [m], alpha [rad], d [m], theta [rad]."""

    a: Length = 0.0
    alpha: Angle = 0.0
    d: Length = 0.0
    theta: Angle = 0.0


JointRange = Annotated[list[Angle], Field(min_length=2, max_length=2)]


class RobotLimits(ApiModel):
    """Joint limits: position ranges [[lo, hi] x 6] [rad], velocity [rad/s], acceleration
    [rad/s^2], jerk [rad/s^3]."""

    position: Annotated[list[JointRange], Field(min_length=6, max_length=6)]
    velocity: PositiveVec6
    acceleration: PositiveVec6
    jerk: PositiveVec6


class RobotModel(ApiModel):
    """An inline arm model of the HIIKA family (radians and metres)."""

    name: Annotated[str, Field(min_length=1, max_length=64)] = "custom"
    dh: DHTable
    flange: Flange
    limits: RobotLimits
    T_world_base: Matrix4 | None = None
    T_flange_tool: Matrix4 | None = None


RobotRef = Annotated[
    str | RobotModel,
    Field(description="A preset name (see GET /v1/robots) or an inline model."),
]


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


IKMethod = Literal["hiika", "paper", "analytic"]


class IKRequest(ApiModel):
    """Poses in; every IK solution of each pose out."""

    robot: RobotRef = "paper-arm"
    poses: Annotated[list[Pose], Field(min_length=1)]
    method: IKMethod = "hiika"
    seed: Vec6 | None = Field(
        default=None,
        description="A joint vector [rad] near the wanted solutions (for example the previous "
        "point of a path): HIIKA's first estimate of joint 1, and the choice of the free joint "
        "at a singularity.",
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
class StartState(ApiModel):
    """The configuration the trajectory starts from; the first output sample equals it."""

    positions: Vec6


class Interpolation(ApiModel):
    """Cartesian sampling between waypoints."""

    densify: bool = True
    max_step_translation: Annotated[float, Field(gt=0, le=1.0)] = 0.005
    max_step_rotation: Annotated[float, Field(gt=0, le=math.pi)] = 0.05
    precision: Annotated[float, Field(gt=0, le=1.0)] = 0.001
    precision_rotation: Annotated[float, Field(gt=0, le=math.pi)] = 0.01


class BranchOptions(ApiModel):
    """IK branch selection along the path."""

    jump_threshold: Annotated[float, Field(gt=0, le=2 * math.pi)] = Field(
        default=0.5, description="Largest joint change between neighbouring samples [rad]."
    )
    cost: Cost = Field(default="time", description=f"The step cost: {cost_descriptions()}.")
    weights: Annotated[
        list[Annotated[float, Field(ge=0, le=1e6)]], Field(min_length=6, max_length=6)
    ] = [1.0] * 6


Scale = Annotated[float, Field(gt=0, le=1.0)]


class PlanLimits(ApiModel):
    """Overrides of the robot's limits, and scale factors in (0, 1]."""

    velocity: PositiveVec6 | None = None
    acceleration: PositiveVec6 | None = None
    jerk: PositiveVec6 | None = None
    velocity_scale: Scale = 1.0
    acceleration_scale: Scale = 1.0
    jerk_scale: Scale = 1.0


class PlanRequest(ApiModel):
    """A Cartesian path to plan: the same document the CLI reads."""

    robot: RobotRef = "paper-arm"
    start: StartState | None = None
    waypoints: Annotated[list[Pose], Field(min_length=1)]
    interpolation: Interpolation = Interpolation()
    branch: BranchOptions = BranchOptions()
    limits: PlanLimits = PlanLimits()
    sample_period: Annotated[float, Field(ge=0.001, le=1.0)] = 0.004
    ik_method: IKMethod = "hiika"
    layout: Literal["columns", "points"] = "columns"
    deadline_s: Annotated[float, Field(gt=0, le=3600.0)] | None = Field(
        default=None, description="Give up after this long [s]; capped by the server's maximum."
    )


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


PlanResponse = Annotated[PlanColumns | PlanPoints, Field(discriminator="layout")]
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
    in_flight: int
    capacity: int
