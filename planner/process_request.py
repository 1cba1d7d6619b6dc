"""The process fields of the plan request: blends, segment speeds, the tolerance of the
rotation about the tool axis, tool limits and a moving start, and their conversion to the
planner's values (:class:`planner.process.Process`, :class:`planner.process.Start`).

A waypoint may carry ``blend_radius``, ``speed`` and ``orientation_tolerance``; the top level
of the request holds the defaults of ``blend_radius`` and ``orientation_tolerance`` for every
waypoint (a waypoint's own value overrides it) and the ``tool_limits`` of the whole path.
Same rules as the rest of the request: strict, closed, finite, SI units, and bounds on every
number (the constants below).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated

import numpy as np
from pydantic import Field

from .poses import DocumentModel, Pose, Vec6
from .process import Process, Start, ToolLimits

# ---------------------------------------------------------------------------------------- bounds
#: Largest blend radius [m]: a zone wider than the arm's reach means nothing (the planner
#: reduces a radius beyond half of a neighbouring segment anyway, with a warning).
MAX_BLEND_RADIUS = 1.0
#: Range of a tool point speed [m/s] (a segment's ``speed``, ``tool_limits.linear_speed``):
#: industrial arms move their tool at a few m/s at most; the floor, 1 mm/s, bounds the work,
#: since a plan's duration (and its number of samples) grows as the path length over the speed.
TOOL_SPEED_RANGE = (1e-3, 10.0)
#: Range of the tool's angular speed [rad/s] (the floor bounds the duration, as above).
TOOL_ANGULAR_SPEED_RANGE = (1e-3, 100.0)
#: Range of the tool point's acceleration [m/s^2] (100 g at most).
TOOL_ACCELERATION_RANGE = (1e-3, 1000.0)
#: Range of the tool's angular acceleration [rad/s^2].
TOOL_ANGULAR_ACCELERATION_RANGE = (1e-3, 10000.0)

BlendRadius = Annotated[float, Field(ge=0, le=MAX_BLEND_RADIUS)]
ToolSpeed = Annotated[float, Field(ge=TOOL_SPEED_RANGE[0], le=TOOL_SPEED_RANGE[1])]


# ---------------------------------------------------------------------------------------- models
class OrientationTolerance(DocumentModel):
    """How far the orientation may differ from the waypoint's: only by a rotation about the
    tool's own z axis; the tool point and the direction of the tool z axis stay as given."""

    about_tool_z: Annotated[float, Field(ge=0, le=math.pi)] = Field(
        description="Largest rotation about the tool's z axis away from the given orientation, "
        "in [0, pi] [rad]; 0: fixed, pi: free (an axially symmetric tool)."
    )


class ToolLimitsModel(DocumentModel):
    """Limits on the tool's Cartesian motion along the whole path, on top of the joint limits;
    each optional (absent: no limit)."""

    linear_speed: ToolSpeed | None = Field(
        default=None, description="Tool point speed limit, in [1e-3, 10] [m/s]."
    )
    angular_speed: Annotated[
        float, Field(ge=TOOL_ANGULAR_SPEED_RANGE[0], le=TOOL_ANGULAR_SPEED_RANGE[1])
    ] | None = Field(default=None, description="Tool angular speed limit, in [1e-3, 100] [rad/s].")
    linear_acceleration: Annotated[
        float, Field(ge=TOOL_ACCELERATION_RANGE[0], le=TOOL_ACCELERATION_RANGE[1])
    ] | None = Field(
        default=None, description="Tool point acceleration limit, in [1e-3, 1000] [m/s^2]."
    )
    angular_acceleration: Annotated[
        float,
        Field(ge=TOOL_ANGULAR_ACCELERATION_RANGE[0], le=TOOL_ANGULAR_ACCELERATION_RANGE[1]),
    ] | None = Field(
        default=None, description="Tool angular acceleration limit, in [1e-3, 1e4] [rad/s^2]."
    )


class Waypoint(Pose):
    """A tool pose to pass, and how: the corner's blend, the speed of the segment that starts
    here, the freedom of the rotation about the tool axis (absent: the request's defaults)."""

    blend_radius: BlendRadius | None = Field(
        default=None,
        description="The path may leave the waypoint by up to this distance to round its "
        "corner, in [0, 1] [m]; 0: passed exactly; absent: the request's blend_radius. "
        "The first and last waypoints are always exact.",
    )
    speed: ToolSpeed | None = Field(
        default=None,
        description="Limit on the tool point's speed on the segment from this waypoint to the "
        "next, in [1e-3, 10] [m/s]; absent: none (unused on the last waypoint).",
    )
    orientation_tolerance: OrientationTolerance | None = Field(
        default=None,
        description="Freedom of the rotation about the tool's z axis [rad]; absent: the "
        "request's orientation_tolerance.",
    )


class StartState(DocumentModel):
    """The state the trajectory starts from; the first output sample equals it."""

    positions: Vec6 = Field(description="Joint positions [rad], within the joint limits.")
    velocities: Vec6 = Field(
        default=[0.0] * 6, description="Joint velocities [rad/s], within the limits (0)."
    )
    accelerations: Vec6 = Field(
        default=[0.0] * 6, description="Joint accelerations [rad/s^2], within the limits (0)."
    )


# ---------------------------------------------------------------------------------------- values
def process_of(
    waypoints: Sequence[Waypoint],
    *,
    blend_radius: float = 0.0,
    orientation_tolerance: OrientationTolerance | None = None,
    tool_limits: ToolLimitsModel | None = None,
) -> Process:
    """The process of validated waypoints: each one's own value, else the request's default.

    Args:
        waypoints: The request's waypoints (m of them).
        blend_radius: The request's default blend radius [m].
        orientation_tolerance: The request's default tolerance about tool z, or None (0).
        tool_limits: The request's tool limits, or None (none).

    Returns:
        Blend radius (m,) [m], speed (m,) [m/s] (inf where absent), roll tolerance (m,)
        [rad] and the tool limits.
    """
    default_roll = 0.0 if orientation_tolerance is None else orientation_tolerance.about_tool_z
    blend = [blend_radius if w.blend_radius is None else w.blend_radius for w in waypoints]
    speed = [math.inf if w.speed is None else w.speed for w in waypoints]
    roll = [default_roll if w.orientation_tolerance is None
            else w.orientation_tolerance.about_tool_z for w in waypoints]  # fmt: skip
    limits = ToolLimits() if tool_limits is None else ToolLimits(**tool_limits.model_dump())
    return Process(np.array(blend, dtype=np.float64), np.array(speed, dtype=np.float64),
                   np.array(roll, dtype=np.float64), limits)  # fmt: skip


def start_of(state: StartState | None) -> Start | None:
    """The start state of a request's ``start`` (positions [rad], velocities [rad/s],
    accelerations [rad/s^2], each shape (6,)), or None."""
    if state is None:
        return None
    return Start(np.array(state.positions, dtype=np.float64),
                 np.array(state.velocities, dtype=np.float64),
                 np.array(state.accelerations, dtype=np.float64))  # fmt: skip
