"""Poses in documents: the strict base of every document model, its number types, and a tool
pose as named fields (position [m], unit quaternion), with its conversions to and from 4x4
matrices.

Quaternions exist only here, as named fields ``{"w", "x", "y", "z"}``. The plan request
(:mod:`planner.request`), the robot models (:mod:`planner.robot_model`) and the HTTP service's
FK and IK documents are built from these pieces.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from hiika import matrices_to_quaternions, quaternions_to_matrices

from .types import FloatArray

#: A quaternion whose norm differs from 1 by more than this is rejected, not normalised: CAM
#: tools emit unnormalised quaternions that would silently move the robot to a different pose.
#: Within it, the quaternion is divided by its norm.
QUATERNION_NORM_TOLERANCE = 1e-3

#: Largest magnitude of a length in a request [m] (positions, DH lengths; as hiika's bound).
MAX_LENGTH = 1000.0
#: Largest magnitude of an angle in a request [rad] (DH angles, joint limits).
MAX_ANGLE = 100.0


def document_error(kind: str, template: str, /, **context: Any) -> PydanticCustomError:
    """A validation error of a document rule (not of the schema), its message final text.

    pydantic fills only the plain ``{name}`` placeholders of a custom error's template, one
    key after another: a format spec (``{norm:.6g}``) or a conversion (``{name!r}``) reaches
    the client unfilled, and a value holding a placeholder (a robot named ``"{known}"``) is
    altered. So the template is filled here by :meth:`str.format`; the context is kept for
    Python callers (``err.errors()[i]["ctx"]``) unless the filled text contains one of its
    placeholders, which pydantic would fill again.

    Args:
        kind: The error type (``err.errors()[i]["type"]``), e.g. ``"quaternion_norm"``.
        template: A :meth:`str.format` template over ``context``.
        context: The values the message names.
    """
    message = template.format(**context)
    again = any("{" + key + "}" in message for key in context)
    return PydanticCustomError(kind, message, None if again else context)


class DocumentModel(BaseModel):
    """Base of every model of a document: strict, closed, finite, immutable."""

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)


Vec6 = Annotated[list[float], Field(min_length=6, max_length=6)]
"""Exactly six finite numbers, one per joint."""
Matrix4 = Annotated[
    list[Annotated[list[float], Field(min_length=4, max_length=4)]],
    Field(
        min_length=4, max_length=4,
        description="A rigid transform as four rows [R p; 0 0 0 1]: R orthonormal with "
        "determinant +1 and the bottom row 0 0 0 1 (to about 1e-9), p the translation [m], "
        "|p_i| <= 1000 m; anything else (a scale, a shear, a reflection) is refused.",
    ),
]  # fmt: skip
Length = Annotated[float, Field(ge=-MAX_LENGTH, le=MAX_LENGTH)]
Angle = Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]


class Position(DocumentModel):
    """A point in the world frame [m]."""

    x: Length = Field(description="x coordinate [m].")
    y: Length = Field(description="y coordinate [m].")
    z: Length = Field(description="z coordinate [m].")


class Orientation(DocumentModel):
    """A unit quaternion, scalar first by name: sqrt(w^2 + x^2 + y^2 + z^2) must be within
    1e-3 of 1 (within it the quaternion is divided by its norm; beyond it, a zero quaternion
    included, it is refused with the error type quaternion_norm, not normalised). So each
    component lies in [-1.001, 1.001]; JSON Schema cannot say the norm rule itself."""

    w: float = Field(description="Scalar part, cos(angle / 2) [1].")
    x: float = Field(description="x of the vector part, sin(angle / 2) axis_x [1].")
    y: float = Field(description="y of the vector part, sin(angle / 2) axis_y [1].")
    z: float = Field(description="z of the vector part, sin(angle / 2) axis_z [1].")

    @model_validator(mode="after")
    def _unit(self) -> Orientation:
        # Products, not **: a huge component overflows to inf (refused), not an error.
        norm = math.sqrt(self.w * self.w + self.x * self.x + self.y * self.y + self.z * self.z)
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise document_error(
                "quaternion_norm",
                "quaternion norm is {norm:.6g}; it must be within {tol:g} of 1 "
                "(it is not normalised for you)",
                norm=norm, tol=QUATERNION_NORM_TOLERANCE,
            )  # fmt: skip
        return self


class Pose(DocumentModel):
    """A tool pose: position [m] and orientation of the tool frame in the world frame."""

    position: Position = Field(description="Tool centre point in the world frame [m].")
    orientation: Orientation = Field(description="Tool frame in the world frame (unit quaternion).")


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
