"""The robot of a document: a preset's name or an inline arm model, and the arm it names.

The inline model is the HIIKA family's data (modified DH table, flange row, joint limits,
base and tool frames; SI units), validated by the same strict, closed, finite models as the
rest of the request (:class:`planner.poses.DocumentModel`); hiika then checks that the arm
belongs to the family (:func:`resolve_robot`), and its complaint is located in the document.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated, Any

import numpy as np
from pydantic import (
    Field,
    GetCoreSchemaHandler,
    GetPydanticSchema,
    ValidationError,
    ValidatorFunctionWrapHandler,
    WrapValidator,
)
from pydantic_core import CoreSchema, InitErrorDetails, core_schema

from hiika import HiikaError, InvalidRobot, Robot, UnknownRobot, load_robot, robot_from_dict
from hiika import robot_names as _robot_names
from hiika.robot import dh_transform

from .poses import Angle, DocumentModel, Length, Matrix4, document_error
from .types import InvalidRequest, Loc

#: Longest joint name (a ROS name: a controller's joint, a URDF joint).
MAX_JOINT_NAME_LENGTH = 64


def _distinct_names(value: Any, handler: ValidatorFunctionWrapHandler) -> list[str]:
    # A controller matches a trajectory's joints by name: a name given twice leaves one joint
    # without a command. Each repetition is located at its own index, ("joint_names", k).
    names: list[str] = handler(value)
    errors = [
        InitErrorDetails(
            type=document_error("duplicate_joint_name",
                                "joint name {name!r} is given twice (first at index {first}); "
                                "the six names must differ", name=name, first=names.index(name)),
            loc=(k,), input=name,
        )
        for k, name in enumerate(names) if name in names[:k]
    ]  # fmt: skip
    if errors:
        raise ValidationError.from_exception_data("joint_names", errors)
    return names


JointNames = Annotated[
    list[Annotated[str, Field(min_length=1, max_length=MAX_JOINT_NAME_LENGTH)]],
    Field(min_length=6, max_length=6, json_schema_extra={"uniqueItems": True}),
    WrapValidator(_distinct_names),
]
"""Six distinct, non-empty joint names of at most 64 characters each, in joint order."""


#: Ranges (low, high] of a joint limit, an inline model's or a request's override, per joint
#: [rad/s, rad/s^2, rad/s^3]: from a crawl to beyond any arm built (industrial arms: a few
#: rad/s, tens of rad/s^2, thousands of rad/s^3).
VELOCITY_RANGE = (1e-3, 1e2)
ACCELERATION_RANGE = (1e-2, 1e4)
JERK_RANGE = (1e-1, 1e6)


VelocityVec6 = Annotated[
    list[Annotated[float, Field(gt=VELOCITY_RANGE[0], le=VELOCITY_RANGE[1])]],
    Field(min_length=6, max_length=6),
]
AccelerationVec6 = Annotated[
    list[Annotated[float, Field(gt=ACCELERATION_RANGE[0], le=ACCELERATION_RANGE[1])]],
    Field(min_length=6, max_length=6),
]
JerkVec6 = Annotated[
    list[Annotated[float, Field(gt=JERK_RANGE[0], le=JERK_RANGE[1])]],
    Field(min_length=6, max_length=6),
]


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

    # ``d`` stays the last property: openapi-python-client's ``from_dict`` binds each property
    # to a local of its name, and a local ``d`` is also the dict it reads the others from
    # (tests/api/test_generated_client.py).
    a: Length = Field(default=0.0, description="Link length a [m].")
    alpha: Angle = Field(default=0.0, description="Link twist alpha [rad].")
    theta: Angle = Field(default=0.0, description="Joint angle theta [rad].")
    d: Length = Field(default=0.0, description="Link offset d [m].")


JointRange = Annotated[list[Angle], Field(min_length=2, max_length=2)]


class RobotLimits(DocumentModel):
    """Joint limits of an inline arm (SI)."""

    position: Annotated[list[JointRange], Field(min_length=6, max_length=6)] = Field(
        description="Position range [lo, hi] of each joint [rad]; a range may exceed 2*pi."
    )
    velocity: VelocityVec6 = Field(
        description=f"Velocity limit of each joint [rad/s], in ({VELOCITY_RANGE[0]:g}, "
        f"{VELOCITY_RANGE[1]:g}]."
    )
    acceleration: AccelerationVec6 = Field(
        description=f"Acceleration limit of each joint [rad/s^2], in "
        f"({ACCELERATION_RANGE[0]:g}, {ACCELERATION_RANGE[1]:g}]."
    )
    jerk: JerkVec6 = Field(
        description=f"Jerk limit of each joint [rad/s^3], in ({JERK_RANGE[0]:g}, "
        f"{JERK_RANGE[1]:g}]."
    )


class RobotModel(DocumentModel):
    """An inline arm model of the HIIKA family (radians and metres)."""

    name: Annotated[str, Field(min_length=1, max_length=64)] = Field(
        default="custom", description="The arm's name, echoed in responses."
    )
    description: Annotated[str, Field(max_length=1000)] = Field(
        default="", description="Free text about the arm."
    )
    joint_names: JointNames | None = Field(
        default=None,
        description="Six distinct joint names of the arm, in joint order, each 1 to "
        f"{MAX_JOINT_NAME_LENGTH} characters (default joint_1 ... joint_6); a request's "
        "top-level joint_names, when given, wins over these.",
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
    return tuple(_robot_names())


def _preset_or_model(value: Any, handler: ValidatorFunctionWrapHandler) -> str | RobotModel:
    # A string is a preset name, anything else an inline model: validating the two as a union
    # would report both members' errors under their type names ("robot.RobotModel.dh.a").
    if isinstance(value, str):
        if value not in _preset_names():
            known = ", ".join(_preset_names())
            raise document_error(
                "unknown_robot", "no robot preset {name!r}; known: {known}", name=value, known=known
            )
        return value
    return handler(value)  # type: ignore[no-any-return]


def _preset_name_schema() -> CoreSchema:
    """A preset name, documented as ``{"type": "string", "enum": [...]}``.

    An enum even with one preset: pydantic writes a one-value literal as ``const``, which
    client generators handle less well than an enum (openapi-python-client 0.29 among them);
    an enum of the names is what a client developer expects of a closed set of strings.
    """
    names = list(_preset_names())

    def js(_schema: CoreSchema, _handler: Any) -> dict[str, Any]:
        return {"type": "string", "enum": names}

    return core_schema.literal_schema(names, metadata={"pydantic_js_functions": [js]})


def _robot_ref_schema(source: Any, handler: GetCoreSchemaHandler) -> CoreSchema:
    model = handler.generate_schema(RobotModel)
    either = core_schema.union_schema([_preset_name_schema(), handler.generate_schema(RobotModel)])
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


def flange_row(T: Any, tol: float = 1e-12) -> Flange | None:
    """The DH row ``RotX(alpha) TransX(a) RotZ(theta) TransZ(d)`` whose transform is ``T``.

    ``R = RotX(alpha) RotZ(theta)`` has ``R[0, 2] = 0``, ``R[0, 0] = cos theta``,
    ``R[0, 1] = -sin theta``, ``R[1, 2] = -sin alpha``, ``R[2, 2] = cos alpha``; the origin is
    ``(a, -sin(alpha) d, cos(alpha) d)``.

    Args:
        T: A rigid transform, shape (4, 4) [m].
        tol: How far [m, 1] ``T`` may lie from the row's transform.

    Returns:
        The row, or None when no DH row is ``T`` within ``tol`` (a general transform).
    """
    T = np.asarray(T, dtype=np.float64)
    theta = float(np.arctan2(-T[0, 1], T[0, 0]))
    alpha = float(np.arctan2(-T[1, 2], T[2, 2]))
    a = float(T[0, 3])
    d = float(-np.sin(alpha) * T[1, 3] + np.cos(alpha) * T[2, 3])
    if not np.allclose(dh_transform(a, alpha, d, theta), T, rtol=0.0, atol=tol):
        return None
    return Flange(a=a + 0.0, alpha=alpha + 0.0, theta=theta + 0.0, d=d + 0.0)


def preset_model(robot: Robot) -> RobotModel | None:
    """``robot`` as an inline model (``robot`` of a request): a preset to edit and send back.

    Returns None for an arm whose flange transform is no DH row.
    """
    flange = flange_row(robot.T_6_flange)
    if flange is None:
        return None
    return RobotModel(
        name=robot.name, description=robot.description, joint_names=list(robot.joint_names),
        dh=DHTable(a=robot.dh_a.tolist(), alpha=robot.dh_alpha.tolist(), d=robot.dh_d.tolist(),
                   theta_offset=robot.dh_theta_offset.tolist()),
        flange=flange,
        limits=RobotLimits(position=np.stack([robot.q_min, robot.q_max], axis=1).tolist(),
                           velocity=robot.v_max.tolist(), acceleration=robot.a_max.tolist(),
                           jerk=robot.j_max.tolist()),
        T_world_base=robot.T_world_base.tolist(), T_flange_tool=robot.T_flange_tool.tolist(),
    )  # fmt: skip
