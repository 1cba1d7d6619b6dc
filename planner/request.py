"""The plan request: its one schema and its conversion to plan() arguments.

The trajectory going back out is :mod:`planner.document`.

The request document (the files of ``examples/``, the body of ``POST /v1/plan``) is defined
once, by the pydantic models of this module: the command line (``python -m planner plan FILE``)
and the HTTP service (``api.schemas`` re-uses these models) validate with the same models, so
they accept and reject the same documents, with the same error locations. A location is a
tuple from the top of the document, ``("waypoints", 3, "orientation")``, as in pydantic's
``loc``; it stays a tuple up to the HTTP problem (``["body", "waypoints", 3, "orientation"]``).

Every model is strict (no coercion: ``false`` is not a number, ``"1"`` is not a float),
closed (unknown keys are errors) and finite (no NaN or infinity). The bounds are the constants
below; the defaults of the options are those of :class:`planner.PlanOptions`.
:func:`planner.plan` checks its own options (for callers who pass arrays, not documents) with
these same models (:func:`check_options`). Quaternions exist only here, as named fields
``{"w", "x", "y", "z"}``.

Request layout (SI units; see the models for every field)::

    {"robot": "paper-arm" | {inline model},
     ["start": {"positions": [6 numbers]}],
     "waypoints": [{"position": {"x", "y", "z"}, "orientation": {"w", "x", "y", "z"}}, ...],
     ["interpolation": {"densify", "max_step_translation", "max_step_rotation",
                        "precision", "precision_rotation"}],
     ["branch": {"jump_threshold", "cost", "weights": [6]}],
     ["limits": {"velocity": [6], "acceleration": [6], "jerk": [6],
                 "velocity_scale", "acceleration_scale", "jerk_scale"}],
     ["sample_period": 0.004], ["ik_method": "hiika"],
     ["layout": "columns" | "points"], ["deadline_s": 10.0]}   (the last two: for the service)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    GetPydanticSchema,
    ValidationError,
    ValidatorFunctionWrapHandler,
    model_validator,
)
from pydantic_core import CoreSchema, PydanticCustomError, core_schema

from hiika import (
    HiikaError,
    InvalidRobot,
    Robot,
    UnknownRobot,
    load_robot,
    matrices_to_quaternions,
    quaternions_to_matrices,
    robot_from_dict,
    robot_names,
)

from .document import Layout
from .step_costs import Cost, cost_descriptions
from .types import (
    ErrorItem,
    FloatArray,
    InvalidRequest,
    Limits,
    Loc,
    PlanOptions,
    format_loc,
)

# ---------------------------------------------------------------------------------------- bounds
#: A quaternion whose norm differs from 1 by more than this is rejected, not normalised: CAM
#: tools emit unnormalised quaternions that would silently move the robot to a different pose.
#: Within it, the quaternion is divided by its norm.
QUATERNION_NORM_TOLERANCE = 1e-3

#: Bounds of the output sample period [s]: controllers want at least 1 ms between points
#: (see the service notes), and a coarser grid than 1 s checks nothing.
SAMPLE_PERIOD_RANGE = (1e-3, 1.0)

#: Largest magnitude of a length in a request [m] (positions, DH lengths; as hiika's bound).
MAX_LENGTH = 1000.0
#: Largest magnitude of an angle in a request [rad] (DH angles, joint limits).
MAX_ANGLE = 100.0
#: Upper bounds of the sampling steps and of the precision check: a step or a tolerance [m]
#: larger than the arm, or a rotation [rad] beyond a half turn, means nothing.
MAX_STEP_TRANSLATION = 1.0
MAX_STEP_ROTATION = math.pi
MAX_PRECISION = 1.0
MAX_PRECISION_ROTATION = math.pi
#: Largest jump threshold [rad]: a full turn allows any step.
MAX_JUMP_THRESHOLD = 2.0 * math.pi
#: Largest weight of the "l2" branch cost.
MAX_WEIGHT = 1e6
#: Largest deadline a request may ask for [s]; the service caps it further.
MAX_DEADLINE_S = 3600.0

IKMethod = Literal["hiika", "paper", "analytic"]
"""The IK methods of :func:`hiika.solve_ik` (``hiika.METHODS``)."""
IK_METHODS: tuple[str, ...] = IKMethod.__args__  # type: ignore[attr-defined]

_DEFAULTS = PlanOptions()


# ---------------------------------------------------------------------------------------- models
class DocumentModel(BaseModel):
    """Base of every model of a document: strict, closed, finite, immutable."""

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)


Vec6 = Annotated[list[float], Field(min_length=6, max_length=6)]
"""Exactly six finite numbers, one per joint."""
PositiveVec6 = Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=6, max_length=6)]
Matrix4 = Annotated[
    list[Annotated[list[float], Field(min_length=4, max_length=4)]],
    Field(min_length=4, max_length=4),
]
Length = Annotated[float, Field(ge=-MAX_LENGTH, le=MAX_LENGTH)]
Angle = Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]
class Position(DocumentModel):
    """A point in the world frame [m]."""

    x: Length = Field(description="x coordinate [m].")
    y: Length = Field(description="y coordinate [m].")
    z: Length = Field(description="z coordinate [m].")


class Orientation(DocumentModel):
    """A unit quaternion, scalar first by name; |norm - 1| must not exceed 1e-3 (within it the
    quaternion is divided by its norm; beyond it, it is refused, not normalised)."""

    w: float = Field(description="Scalar part, cos(angle / 2) [1].")
    x: float = Field(description="x of the vector part, sin(angle / 2) axis_x [1].")
    y: float = Field(description="y of the vector part, sin(angle / 2) axis_y [1].")
    z: float = Field(description="z of the vector part, sin(angle / 2) axis_z [1].")

    @model_validator(mode="after")
    def _unit(self) -> Orientation:
        # Products, not **: a huge component overflows to inf (refused), not an error.
        norm = math.sqrt(self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z)
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            # Formatted here: pydantic's templates take {name} only, not format specs.
            raise PydanticCustomError(
                "quaternion_norm",
                f"quaternion norm is {norm:.6g}; it must be within "
                f"{QUATERNION_NORM_TOLERANCE:g} of 1 (it is not normalised for you)",
                {"norm": norm, "tol": QUATERNION_NORM_TOLERANCE},
            )
        return self


class Pose(DocumentModel):
    """A tool pose: position [m] and orientation of the tool frame in the world frame."""

    position: Position = Field(description="Tool centre point in the world frame [m].")
    orientation: Orientation = Field(description="Tool frame in the world frame (unit quaternion).")


class DHTable(DocumentModel):
    """Modified (Craig) DH columns of eq. (1), six values each."""

    a: Annotated[list[Length], Field(min_length=6, max_length=6)] = Field(
        description="Link lengths a_{i-1} [m]."
    )
    alpha: Annotated[list[Angle], Field(min_length=6, max_length=6)] = Field(
        description="Link twists alpha_{i-1} [rad]."
    )
    d: Annotated[list[Length], Field(min_length=6, max_length=6)] = Field(
        description="Link offsets d_i [m]."
    )
    theta_offset: Annotated[list[Angle], Field(min_length=6, max_length=6)] = Field(
        default=[0.0] * 6, description="theta_i = q_i + theta_offset_i [rad]."
    )


class Flange(DocumentModel):
    """The fixed DH row from frame 6 to the flange (the paper's T67)."""

    a: Length = Field(default=0.0, description="a [m].")
    alpha: Angle = Field(default=0.0, description="alpha [rad].")
    d: Length = Field(default=0.0, description="d [m].")
    theta: Angle = Field(default=0.0, description="theta [rad].")


JointRange = Annotated[list[Angle], Field(min_length=2, max_length=2)]


class RobotLimits(DocumentModel):
    """Joint limits of an inline arm (SI)."""

    position: Annotated[list[JointRange], Field(min_length=6, max_length=6)] = Field(
        description="Position range [lo, hi] of each joint [rad]; a range may exceed 2*pi."
    )
    velocity: PositiveVec6 = Field(description="Velocity limit of each joint [rad/s].")
    acceleration: PositiveVec6 = Field(description="Acceleration limit of each joint [rad/s^2].")
    jerk: PositiveVec6 = Field(description="Jerk limit of each joint [rad/s^3].")


class RobotModel(DocumentModel):
    """An inline arm model of the HIIKA family (radians and metres)."""

    name: Annotated[str, Field(min_length=1, max_length=64)] = Field(
        default="custom", description="The arm's name, echoed in responses."
    )
    description: Annotated[str, Field(max_length=1000)] = Field(
        default="", description="Free text about the arm."
    )
    joint_names: Annotated[
        list[Annotated[str, Field(min_length=1, max_length=64)]], Field(min_length=6, max_length=6)
    ] | None = Field(
        default=None,
        description="Six joint names for the trajectory (default joint_1 ... joint_6).",
    )
    dh: DHTable = Field(description="The DH table (modified convention) [m, rad].")
    flange: Flange = Field(description="Frame 6 to the flange [m, rad].")
    limits: RobotLimits = Field(description="Joint limits [rad, rad/s, rad/s^2, rad/s^3].")
    T_world_base: Matrix4 | None = Field(
        default=None, description="The arm's base in the world frame, 4x4 rows [m] (identity)."
    )
    T_flange_tool: Matrix4 | None = Field(
        default=None, description="The tool centre point on the flange, 4x4 rows [m] (identity)."
    )


@lru_cache(maxsize=1)
def _preset_names() -> tuple[str, ...]:
    return tuple(robot_names())


def _preset_or_model(value: Any, handler: ValidatorFunctionWrapHandler) -> str | RobotModel:
    # A string is a preset name, anything else an inline model: validating the two as a union
    # would report both members' errors under their type names ("robot.RobotModel.dh.a").
    if isinstance(value, str):
        if value not in _preset_names():
            known = ", ".join(_preset_names())
            raise PydanticCustomError(
                "unknown_robot", "no robot preset {name!r}; known: {known}",
                {"name": value, "known": known},
            )  # fmt: skip
        return value
    return handler(value)  # type: ignore[no-any-return]


def _robot_ref_schema(source: Any, handler: GetCoreSchemaHandler) -> CoreSchema:
    model = handler.generate_schema(RobotModel)
    either = core_schema.union_schema([
        core_schema.literal_schema(list(_preset_names())), handler.generate_schema(RobotModel)
    ])  # fmt: skip
    return core_schema.no_info_wrap_validator_function(
        _preset_or_model, model, json_schema_input_schema=either,
        serialization=core_schema.plain_serializer_function_ser_schema(
            lambda v: v, return_schema=either),
    )  # fmt: skip


RobotRef = Annotated[
    str | RobotModel,
    GetPydanticSchema(_robot_ref_schema),
    Field(description="A preset name (see GET /v1/robots) or an inline model."),
]


class StartState(DocumentModel):
    """The configuration the trajectory starts from; the first output sample equals it."""

    positions: Vec6 = Field(description="Joint positions [rad], within the joint limits.")


class Interpolation(DocumentModel):
    """Cartesian sampling between waypoints, and the precision check of the joint path."""

    densify: bool = Field(
        default=_DEFAULTS.densify,
        description="Sample between the waypoints (false: the waypoints are the path).",
    )
    max_step_translation: Annotated[float, Field(gt=0, le=MAX_STEP_TRANSLATION)] = Field(
        default=_DEFAULTS.max_step_translation,
        description="Largest Cartesian step between path samples [m].",
    )
    max_step_rotation: Annotated[float, Field(gt=0, le=MAX_STEP_ROTATION)] = Field(
        default=_DEFAULTS.max_step_rotation,
        description="Largest rotation between path samples [rad].",
    )
    precision: Annotated[float, Field(gt=0, le=MAX_PRECISION)] = Field(
        default=_DEFAULTS.precision,
        description="Allowed distance of the joint path's tool from the Cartesian path [m].",
    )
    precision_rotation: Annotated[float, Field(gt=0, le=MAX_PRECISION_ROTATION)] = Field(
        default=_DEFAULTS.precision_rotation,
        description="Allowed rotation of the joint path's tool from the Cartesian path [rad].",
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


Scale = Annotated[float, Field(gt=0, le=1.0)]


class PlanLimits(DocumentModel):
    """Overrides of the robot's limits, and scale factors in (0, 1] applied on top."""

    velocity: PositiveVec6 | None = Field(
        default=None, description="Velocity limit of each joint [rad/s] (the robot's)."
    )
    acceleration: PositiveVec6 | None = Field(
        default=None, description="Acceleration limit of each joint [rad/s^2] (the robot's)."
    )
    jerk: PositiveVec6 | None = Field(
        default=None, description="Jerk limit of each joint [rad/s^3] (the robot's)."
    )
    velocity_scale: Scale = Field(
        default=_DEFAULTS.velocity_scale, description="Factor on the velocity limits [1]."
    )
    acceleration_scale: Scale = Field(
        default=_DEFAULTS.acceleration_scale, description="Factor on the acceleration limits [1]."
    )
    jerk_scale: Scale = Field(
        default=_DEFAULTS.jerk_scale, description="Factor on the jerk limits [1]."
    )


SamplePeriod = Annotated[
    float,
    Field(
        ge=SAMPLE_PERIOD_RANGE[0], le=SAMPLE_PERIOD_RANGE[1],
        description="Time between output samples [s] (controllers want at least 1 ms).",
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
    start: StartState | None = Field(
        default=None, description="Start configuration [rad]; when absent, the path's first."
    )
    waypoints: Annotated[list[Pose], Field(min_length=1)] = Field(
        description="Tool poses in the world frame [m], passed exactly and in order."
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
        description="Response layout: column arrays, or JointTrajectory-shaped points.",
    )
    deadline_s: Annotated[float, Field(gt=0, le=MAX_DEADLINE_S)] | None = Field(
        default=None, description="Give up after this long [s]; capped by the server's maximum."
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


#: Request locations (under ``robot``) of the fields hiika's InvalidRobot names.
_ROBOT_FIELDS: dict[str, Loc] = {
    "dh_a": ("dh", "a"), "dh_alpha": ("dh", "alpha"), "dh_d": ("dh", "d"),
    "dh_theta_offset": ("dh", "theta_offset"), "dh": ("dh",), "T_6_flange": ("flange",),
    "T_world_base": ("T_world_base",), "T_flange_tool": ("T_flange_tool",),
    "q_min": ("limits", "position"), "q_max": ("limits", "position"),
    "v_max": ("limits", "velocity"), "a_max": ("limits", "acceleration"),
    "j_max": ("limits", "jerk"), "joint_names": ("joint_names",),
}  # fmt: skip


def robot_error_loc(err: InvalidRobot) -> Loc:
    """Where in a request an InvalidRobot of an inline model lies: ``("robot", "dh", "a")``."""
    return ("robot", *_ROBOT_FIELDS.get(err.field, ()))


# ---------------------------------------------------------------------------------------- values
@dataclass(frozen=True)
class PlanArguments:
    """The arguments of :func:`planner.plan` of a request.

    Attributes:
        robot: The arm (a preset or the inline model).
        waypoints: Tool poses in the world frame, shape (m, 4, 4) [m].
        start: Start configuration, shape (6,) [rad], or None.
        options: Sampling, branch and timing options (the scale factors included).
        limits: The robot's limits with the request's overrides, unscaled, or None when the
            request overrides none.
    """

    robot: Robot
    waypoints: FloatArray
    start: FloatArray | None
    options: PlanOptions
    limits: Limits | None


@lru_cache(maxsize=32)
def _preset(name: str) -> Robot:
    """A preset, loaded once per process (a Robot is immutable: frozen, read-only arrays)."""
    return load_robot(name)


def resolve_robot(ref: str | RobotModel) -> Robot:
    """The arm of a request's ``robot``: a preset (cached per process) or the inline model.

    Raises:
        InvalidRequest: an inline model outside the HIIKA family (or a preset that vanished),
            located in the model (``("robot", "dh")``).
    """
    if isinstance(ref, str):
        try:
            return _preset(ref)
        except UnknownRobot as err:
            raise InvalidRequest(("robot",), str(err)) from err
    try:
        return robot_from_dict(ref.model_dump(exclude_none=True))
    except InvalidRobot as err:
        raise InvalidRequest(robot_error_loc(err), str(err)) from err
    except HiikaError as err:
        raise InvalidRequest(("robot",), str(err)) from err


def pose_matrices(poses: Sequence[Pose]) -> FloatArray:
    """Poses of validated waypoints as ``T_world_tool`` matrices, shape (m, 4, 4) [m].

    One vectorised pass. The quaternion is within 1e-3 of unit norm (the schema checks it);
    it is divided by its norm so that the rotation block is orthonormal to machine precision.
    """
    a = np.array(
        [(p.position.x, p.position.y, p.position.z,
          p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z) for p in poses],
        dtype=np.float64,
    ).reshape(-1, 7)  # fmt: skip
    px, py, pz, w, x, y, z = a.T
    # Summed in component order, as the scalar parser of before did: the same bits.
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    T = np.zeros((a.shape[0], 4, 4))
    T[:, :3, :3] = quaternions_to_matrices(w / norm, x / norm, y / norm, z / norm)
    T[:, 0, 3], T[:, 1, 3], T[:, 2, 3] = px, py, pz
    T[:, 3, 3] = 1.0
    return T


def plan_arguments(req: PlanRequest) -> PlanArguments:
    """The arguments of :func:`planner.plan` of a validated request.

    Raises:
        InvalidRequest: an inline robot outside the HIIKA family (see :func:`resolve_robot`).
    """
    robot = resolve_robot(req.robot)
    start = None if req.start is None else np.array(req.start.positions, dtype=np.float64)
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
    return PlanArguments(robot, pose_matrices(req.waypoints), start, options, limits)


def parse_request(data: Any) -> PlanArguments:
    """Validate a request document (the decoded JSON) and return the arguments of plan().

    Raises:
        InvalidRequest: located (``loc=("waypoints", 3, "orientation")``, ``index=3``), with
            every violation in ``errors``: unknown or missing keys, wrong types, booleans or
            non-finite values where numbers belong, values out of bounds, non-unit
            quaternions, an inline robot outside the HIIKA family.
    """
    return plan_arguments(validate_request(data))


def matrix_to_quaternion(R: FloatArray) -> dict[str, float]:
    """Named unit quaternion ``{"w", "x", "y", "z"}`` (w >= 0) of a rotation matrix (3, 3)."""
    w, x, y, z = matrices_to_quaternions(np.asarray(R, dtype=np.float64)[None])
    return {"w": float(w[0]), "x": float(x[0]), "y": float(y[0]), "z": float(z[0])}


def pose_to_dict(T: FloatArray) -> dict[str, dict[str, float]]:
    """A waypoint in the request layout from a pose (4, 4) [m]."""
    p = np.asarray(T, dtype=np.float64)[:3, 3]
    return {
        "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
        "orientation": matrix_to_quaternion(np.asarray(T)[:3, :3]),
    }
