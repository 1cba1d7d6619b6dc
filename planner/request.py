"""The plan request: its one schema and its conversion to plan() arguments.

The trajectory going back out is :mod:`planner.document`.

The request document (the files of ``examples/``, the body of ``POST /v1/plan``) is defined
once, by the pydantic models of this module and of the modules it is built from
(:mod:`planner.poses`: the base model, poses; :mod:`planner.robot_model`: the robot;
:mod:`planner.process_request`: the waypoints' process fields, tool limits, the start state).
The command line (``python -m planner plan FILE``) and the HTTP service (``api.schemas``
re-uses these models) validate with the same models, so they accept and reject the same
documents, with the same error locations. A location is a tuple from the top of the
document, ``("waypoints", 3, "orientation")``, as in pydantic's ``loc``; it stays a tuple up
to the HTTP problem (``["body", "waypoints", 3, "orientation"]``).

Every model is strict (no coercion: ``false`` is not a number, ``"1"`` is not a float),
closed (unknown keys are errors) and finite (no NaN or infinity). The bounds are the constants
below and in the modules above; the defaults of the options are those of
:class:`planner.PlanOptions`. :func:`planner.plan` checks its own options (for callers who pass
arrays, not documents) with these same models (:func:`check_options`).

Request layout (SI units; see the models for every field)::

    {"robot": "paper-arm" | {inline model}, ["joint_names": [6 names]],
     ["start": {"positions": [6], ["velocities": [6]], ["accelerations": [6]]}],
     "waypoints": [{"position": {"x", "y", "z"}, "orientation": {"w", "x", "y", "z"},
                    ["blend_radius"], ["speed"], ["orientation_tolerance": {"about_tool_z"}]},
                   ...],
     ["blend_radius": 0.0], ["orientation_tolerance": {"about_tool_z"}],
     ["tool_limits": {"linear_speed", "angular_speed", "linear_acceleration",
                      "angular_acceleration"}],
     ["interpolation": {"densify", "max_step_translation", "max_step_rotation",
                        "precision", "precision_rotation"}],
     ["branch": {"jump_threshold", "cost", "weights": [6]}],
     ["limits": {"velocity": [6], "acceleration": [6], "jerk": [6],
                 "velocity_scale", "acceleration_scale", "jerk_scale"}],
     ["sample_period": 0.004], ["ik_method": "hiika"],
     ["layout": "columns" | "points" | "ros"], ["deadline_s": 10.0]}   (the last two: for
                                                                          the service)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError

from hiika import Robot

from .document import Layout
from .poses import (
    QUATERNION_NORM_TOLERANCE,
    DocumentModel,
    Matrix4,
    Orientation,
    Pose,
    Position,
    Vec6,
    matrix_to_quaternion,
    pose_matrices,
    pose_to_dict,
)
from .process import Process, Start
from .process_request import (
    BlendRadius,
    OrientationTolerance,
    StartState,
    ToolLimitsModel,
    Waypoint,
    process_of,
    start_of,
)
from .robot_model import (
    ACCELERATION_RANGE,
    JERK_RANGE,
    VELOCITY_RANGE,
    AccelerationVec6,
    DHTable,
    Flange,
    JerkVec6,
    JointNames,
    RobotLimits,
    RobotModel,
    RobotRef,
    VelocityVec6,
    resolve_robot,
    robot_error_loc,
)
from .step_costs import Cost, cost_descriptions
from .types import ErrorItem, FloatArray, InvalidRequest, Limits, PlanOptions, format_loc

__all__ = [  # this module's names, and those of the modules it is built from that callers use
    "IK_METHODS", "QUATERNION_NORM_TOLERANCE", "SAMPLE_PERIOD_RANGE", "BranchOptions", "DHTable",
    "DocumentModel", "Flange", "IKMethod", "Interpolation", "JointNames", "Matrix4", "Orientation",
    "OrientationTolerance", "PlanArguments", "PlanLimits", "PlanRequest", "Pose", "Position",
    "RobotLimits", "RobotModel", "RobotRef", "StartState", "ToolLimitsModel", "Vec6",
    "Waypoint", "check_options", "invalid_request", "matrix_to_quaternion", "parse_request",
    "plan_arguments", "pose_matrices", "pose_to_dict", "resolve_robot", "robot_error_loc",
    "validate_request",
]  # fmt: skip

# ---------------------------------------------------------------------------------------- bounds
#: Bounds of the output sample period [s]: controllers want at least 1 ms between points
#: (see the service notes), and a trajectory sampled coarser than 10 Hz is no command stream.
SAMPLE_PERIOD_RANGE = (1e-3, 0.1)

#: Upper bounds of the sampling steps and of the precision check: a step or a tolerance [m]
#: larger than the arm, or a rotation [rad] beyond a half turn, means nothing.
MAX_STEP_TRANSLATION = 1.0
MAX_STEP_ROTATION = math.pi
MAX_PRECISION = 1.0
MAX_PRECISION_ROTATION = math.pi
#: Lower bounds of the same: a step of 10 um / 1e-4 rad (0.006 deg) is below any arm's
#: repeatability (20 um and more), and a precision of 1 um / 1e-5 rad is below what its
#: encoders resolve; finer asks for work without a physical effect (planner.budget).
MIN_STEP_TRANSLATION = 1e-5
MIN_STEP_ROTATION = 1e-4
MIN_PRECISION = 1e-6
MIN_PRECISION_ROTATION = 1e-5
#: Smallest scale factor on a limit: 0.1 % of an arm's speed is a crawl (1 mm/s at 1 m/s);
#: slower motions last longer than a plan may (planner.budget).
MIN_SCALE = 1e-3
#: Largest jump threshold [rad]: a full turn allows any step.
MAX_JUMP_THRESHOLD = 2.0 * math.pi
#: Largest weight of the "l2" branch cost.
MAX_WEIGHT = 1e6
#: Largest deadline a request may ask for [s]; the service caps it further.
MAX_DEADLINE_S = 3600.0
#: A deadline must exceed this [s]: a tenth of the monotonic clock's resolution (1 ns), so that
#: denormals such as 5e-324 are refused while a deadline of 1 ns is still accepted (and answered
#: by a fast 504). Exclusive, as the bound at 0 was.
MIN_DEADLINE_S = 1e-10

IKMethod = Literal["hiika", "paper", "analytic"]
"""The IK methods of :func:`hiika.solve_ik` (``hiika.METHODS``)."""
IK_METHODS: tuple[str, ...] = IKMethod.__args__  # type: ignore[attr-defined]

_DEFAULTS = PlanOptions()


# ---------------------------------------------------------------------------------------- models
class Interpolation(DocumentModel):
    """Cartesian sampling between waypoints, and the precision check of the joint path."""

    densify: bool = Field(
        default=_DEFAULTS.densify,
        description="Sample between the waypoints (false: the waypoints are the path).",
    )
    max_step_translation: Annotated[
        float, Field(ge=MIN_STEP_TRANSLATION, le=MAX_STEP_TRANSLATION)
    ] = Field(
        default=_DEFAULTS.max_step_translation,
        description=f"Largest Cartesian step between path samples [m], in "
        f"[{MIN_STEP_TRANSLATION:g}, {MAX_STEP_TRANSLATION:g}] (finer than an arm repeats).",
    )
    max_step_rotation: Annotated[float, Field(ge=MIN_STEP_ROTATION, le=MAX_STEP_ROTATION)] = Field(
        default=_DEFAULTS.max_step_rotation,
        description=f"Largest rotation between path samples [rad], in "
        f"[{MIN_STEP_ROTATION:g}, pi].",
    )
    precision: Annotated[float, Field(ge=MIN_PRECISION, le=MAX_PRECISION)] = Field(
        default=_DEFAULTS.precision,
        description=f"Allowed distance of the joint path's tool from the Cartesian path [m], "
        f"in [{MIN_PRECISION:g}, {MAX_PRECISION:g}].",
    )
    precision_rotation: Annotated[
        float, Field(ge=MIN_PRECISION_ROTATION, le=MAX_PRECISION_ROTATION)
    ] = Field(
        default=_DEFAULTS.precision_rotation,
        description=f"Allowed rotation of the joint path's tool from the Cartesian path "
        f"[rad], in [{MIN_PRECISION_ROTATION:g}, pi].",
    )


class BranchOptions(DocumentModel):
    """IK branch selection along the path (dynamic programming over the ladder of solutions)."""

    jump_threshold: Annotated[float, Field(gt=0, le=MAX_JUMP_THRESHOLD)] = Field(
        default=_DEFAULTS.jump_threshold,
        description="Largest joint change between neighbouring samples [rad].",
    )
    cost: Cost = Field(
        default=_DEFAULTS.cost, description=f"The step cost minimised: {cost_descriptions()}."
    )
    weights: Annotated[
        list[Annotated[float, Field(gt=0, le=MAX_WEIGHT)]], Field(min_length=6, max_length=6)
    ] = Field(
        default=list(_DEFAULTS.weights),
        description='Per-joint weights of the "l2" cost [1] (dimensionless).',
    )


Scale = Annotated[float, Field(ge=MIN_SCALE, le=1.0)]


class PlanLimits(DocumentModel):
    """Overrides of the robot's limits, and scale factors in [MIN_SCALE, 1] applied on top."""

    velocity: VelocityVec6 | None = Field(
        default=None, description=f"Velocity limit of each joint [rad/s] (the robot's), in "
        f"({VELOCITY_RANGE[0]:g}, {VELOCITY_RANGE[1]:g}].",
    )
    acceleration: AccelerationVec6 | None = Field(
        default=None, description=f"Acceleration limit of each joint [rad/s^2] (the robot's), "
        f"in ({ACCELERATION_RANGE[0]:g}, {ACCELERATION_RANGE[1]:g}].",
    )
    jerk: JerkVec6 | None = Field(
        default=None, description=f"Jerk limit of each joint [rad/s^3] (the robot's), in "
        f"({JERK_RANGE[0]:g}, {JERK_RANGE[1]:g}].",
    )
    velocity_scale: Scale = Field(
        default=_DEFAULTS.velocity_scale,
        description=f"Factor on the velocity limits [1], in [{MIN_SCALE:g}, 1].",
    )
    acceleration_scale: Scale = Field(
        default=_DEFAULTS.acceleration_scale,
        description=f"Factor on the acceleration limits [1], in [{MIN_SCALE:g}, 1].",
    )
    jerk_scale: Scale = Field(
        default=_DEFAULTS.jerk_scale,
        description=f"Factor on the jerk limits [1], in [{MIN_SCALE:g}, 1].",
    )


SamplePeriod = Annotated[
    float,
    Field(
        ge=SAMPLE_PERIOD_RANGE[0], le=SAMPLE_PERIOD_RANGE[1],
        description=f"Time between output samples [s], in [{SAMPLE_PERIOD_RANGE[0]:g}, "
        f"{SAMPLE_PERIOD_RANGE[1]:g}] (controllers want at least 1 ms).",
    ),
]  # fmt: skip
IKMethodField = Annotated[
    IKMethod,
    Field(description='The IK solver: "hiika" (exact, complete), "analytic" (closed form, the '
                      'same solutions) or "paper" (Algorithm 1 as printed, approximate).'),
]  # fmt: skip


class PlanRequest(DocumentModel):
    """A Cartesian path to plan: the document of ``examples/*.json``, the CLI and the service."""

    robot: RobotRef = "paper-arm"
    joint_names: JointNames | None = Field(
        default=None,
        description="Six distinct joint names, in joint order, each 1 to 64 characters, as the "
        "controller knows them: they name the joints of the trajectory in every layout "
        "(joint_names; ros: trajectory.joint_names), overriding the robot's, a preset's "
        "(joint_1 ... joint_6) or an inline model's own joint_names. Absent: the robot's.",
    )
    start: StartState | None = Field(
        default=None,
        description="Start state [rad, rad/s, rad/s^2]; when absent, the path's first "
        "configuration, at rest.",
    )
    waypoints: Annotated[list[Waypoint], Field(min_length=1)] = Field(
        description="Tool poses in the world frame [m], passed in order: exactly, or within "
        "their blend radius."
    )
    blend_radius: BlendRadius = Field(
        default=0.0,
        description="Blend radius of every waypoint without its own, in [0, 1] [m]; 0: exact.",
    )
    orientation_tolerance: OrientationTolerance | None = Field(
        default=None,
        description="Tolerance about tool z of every waypoint without its own [rad]; absent: "
        "the orientation is fixed.",
    )
    tool_limits: ToolLimitsModel = Field(
        default=ToolLimitsModel(),
        description="Limits on the tool's motion [m/s, rad/s, m/s^2, rad/s^2] (none).",
    )
    interpolation: Interpolation = Field(
        default=Interpolation(), description="Sampling and precision [m, rad]."
    )
    branch: BranchOptions = Field(default=BranchOptions(), description="Branch selection [rad].")
    limits: PlanLimits = Field(
        default=PlanLimits(), description="Limit overrides and scales [rad/s, rad/s^2, rad/s^3]."
    )
    sample_period: SamplePeriod = _DEFAULTS.sample_period
    ik_method: IKMethodField = "hiika"
    layout: Layout = Field(
        default="columns",
        description="Response layout: column arrays, JointTrajectory-shaped points, or "
        '"ros": a ROS 2 trajectory_msgs/msg/JointTrajectory as rosbridge carries it.',
    )
    deadline_s: Annotated[float, Field(gt=MIN_DEADLINE_S, le=MAX_DEADLINE_S)] | None = Field(
        default=None,
        description=f"Give up after this long [s], in ({MIN_DEADLINE_S:g}, {MAX_DEADLINE_S:g}]; "
        "capped by the server's maximum (a short one costs a fast 504, no work).",
    )


class _Options(DocumentModel):
    """The parts of a request that :class:`planner.PlanOptions` holds (see check_options)."""

    interpolation: Interpolation
    branch: BranchOptions
    limits: PlanLimits
    sample_period: SamplePeriod
    ik_method: IKMethodField


# ---------------------------------------------------------------------------------------- errors
def invalid_request(err: ValidationError) -> InvalidRequest:
    """The validation errors of a request as one :class:`InvalidRequest` (every error kept)."""
    errors: tuple[ErrorItem, ...] = tuple(
        (tuple(e["loc"]), str(e["type"]), str(e["msg"])) for e in err.errors(include_url=False)
    )
    loc, _, msg = errors[0]
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return InvalidRequest(loc, f"{format_loc(loc)}: {msg}{more}", errors=errors)


def validate_request(data: Any) -> PlanRequest:
    """The request document (decoded JSON) validated by the schema.

    Raises:
        InvalidRequest: every violation, each located (``err.errors``).
    """
    try:
        return PlanRequest.model_validate(data)
    except ValidationError as err:
        raise invalid_request(err) from None



def check_options(o: PlanOptions) -> None:
    """Check options against the request schema, as if they came in a request.

    Raises:
        InvalidRequest: located as in a request (``("limits", "jerk_scale")``, ...).
    """
    try:
        weights: Any = list(o.weights)
    except TypeError:
        weights = o.weights
    doc = {
        "interpolation": {
            "densify": o.densify, "max_step_translation": o.max_step_translation,
            "max_step_rotation": o.max_step_rotation, "precision": o.precision,
            "precision_rotation": o.precision_rotation,
        },
        "branch": {"jump_threshold": o.jump_threshold, "cost": o.cost, "weights": weights},
        "limits": {"velocity_scale": o.velocity_scale, "acceleration_scale": o.acceleration_scale,
                   "jerk_scale": o.jerk_scale},
        "sample_period": o.sample_period,
        "ik_method": o.ik_method,
    }  # fmt: skip
    try:
        _Options.model_validate(doc)
    except ValidationError as err:
        raise invalid_request(err) from None


# ---------------------------------------------------------------------------------------- values
@dataclass(frozen=True)
class PlanArguments:
    """The arguments of :func:`planner.plan` of a request.

    Attributes:
        robot: The arm (a preset or the inline model), named by the request's
            ``joint_names`` when it gives them.
        waypoints: Tool poses in the world frame, shape (m, 4, 4) [m].
        start: The start state (positions [rad], velocities [rad/s], accelerations
            [rad/s^2], each (6,)), or None.
        options: Sampling, branch and timing options (the scale factors included).
        limits: The robot's limits with the request's overrides, unscaled, or None when the
            request overrides none.
        process: Per waypoint blend radius [m], segment speed [m/s] (inf where none), roll
            tolerance [rad], each shape (m,), and the tool limits.
    """

    robot: Robot
    waypoints: FloatArray
    start: Start | None
    options: PlanOptions
    limits: Limits | None
    process: Process


def plan_arguments(req: PlanRequest) -> PlanArguments:
    """The arguments of :func:`planner.plan` of a validated request.

    The request's ``joint_names``, when given, replace the robot's (a preset's or an inline
    model's) in the returned arm, so that every trajectory of it carries them.

    Raises:
        InvalidRequest: an inline robot outside the HIIKA family (see :func:`resolve_robot`).
    """
    robot = resolve_robot(req.robot)
    if req.joint_names is not None:  # the Robot is frozen: a copy with the request's names
        robot = replace(robot, joint_names=tuple(req.joint_names))
    i, b, lim = req.interpolation, req.branch, req.limits
    options = PlanOptions(
        max_step_translation=i.max_step_translation, max_step_rotation=i.max_step_rotation,
        precision=i.precision, precision_rotation=i.precision_rotation, densify=i.densify,
        jump_threshold=b.jump_threshold, cost=b.cost, weights=tuple(b.weights),
        sample_period=req.sample_period, velocity_scale=lim.velocity_scale,
        acceleration_scale=lim.acceleration_scale, jerk_scale=lim.jerk_scale,
        ik_method=req.ik_method,
    )  # fmt: skip
    limits = None
    if lim.velocity is not None or lim.acceleration is not None or lim.jerk is not None:
        def given(v: list[float] | None, default: FloatArray) -> FloatArray:
            return default.copy() if v is None else np.array(v, dtype=np.float64)

        limits = Limits(
            q_min=robot.q_min.copy(), q_max=robot.q_max.copy(),
            v_max=given(lim.velocity, robot.v_max), a_max=given(lim.acceleration, robot.a_max),
            j_max=given(lim.jerk, robot.j_max),
        )  # fmt: skip
    process = process_of(req.waypoints, blend_radius=req.blend_radius,
                         orientation_tolerance=req.orientation_tolerance,
                         tool_limits=req.tool_limits)  # fmt: skip
    return PlanArguments(robot, pose_matrices(req.waypoints), start_of(req.start), options,
                         limits, process)  # fmt: skip


def parse_request(data: Any) -> PlanArguments:
    """Validate a request document (the decoded JSON) and return the arguments of plan().

    Raises:
        InvalidRequest: located (``loc=("waypoints", 3, "orientation")``, ``index=3``), with
            every violation in ``errors``: unknown or missing keys, wrong types, booleans or
            non-finite values where numbers belong, values out of bounds, non-unit
            quaternions, an inline robot outside the HIIKA family.
    """
    return plan_arguments(validate_request(data))
