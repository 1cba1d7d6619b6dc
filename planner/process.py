"""What a process engineer specifies beyond the poses: blends, tool speeds, a free tool roll, a
moving start. Plain values (SI units), built by :mod:`planner.request` from a document or by a
caller of :func:`planner.plan` directly; every stage reads them from here.

- :class:`ToolLimits`: limits on the tool point's linear and the tool's angular speed and
  acceleration, on top of the joint limits (constraints of TOPP-RA, checked on dense samples).
- :class:`Process`: per request waypoint, the blend radius, the speed limit of the segment that
  starts there, and the tolerance of the rotation about the tool's own z axis.
- :class:`Start`: the state the trajectory starts from (position, velocity, acceleration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .types import FloatArray, InvalidRequest


@dataclass(frozen=True)
class ToolLimits:
    """Limits on the tool's Cartesian motion; None: no limit.

    Attributes:
        linear_speed: Tool point speed [m/s].
        angular_speed: Tool angular speed [rad/s].
        linear_acceleration: Tool point acceleration [m/s^2].
        angular_acceleration: Tool angular acceleration [rad/s^2].
    """

    linear_speed: float | None = None
    angular_speed: float | None = None
    linear_acceleration: float | None = None
    angular_acceleration: float | None = None

    @property
    def any(self) -> bool:
        """Whether any limit is set."""
        return any(v is not None for v in self.as_dict().values())

    def as_dict(self) -> dict[str, float | None]:
        """The four limits by name."""
        return {
            "linear_speed": self.linear_speed,
            "angular_speed": self.angular_speed,
            "linear_acceleration": self.linear_acceleration,
            "angular_acceleration": self.angular_acceleration,
        }


@dataclass(frozen=True)
class Process:
    """Per request waypoint process settings (arrays of length m, the number of waypoints).

    Attributes:
        blend_radius: Radius within which the path may leave waypoint i to round its corner
            [m], shape (m,), >= 0; 0: passed exactly. The first and last are always exact.
        speed: Limit on the tool point's linear speed on the segment from waypoint i to
            i + 1 [m/s], shape (m,), > 0; inf: none (the last entry is unused).
        roll_tolerance: How far the rotation about the tool's z axis may differ from waypoint
            i's orientation [rad], shape (m,), in [0, pi]; pi: free. Samples between two
            waypoints take the smaller of their tolerances.
        tool_limits: Limits on the tool's motion along the whole path.
    """

    blend_radius: FloatArray
    speed: FloatArray
    roll_tolerance: FloatArray
    tool_limits: ToolLimits = field(default_factory=ToolLimits)

    @classmethod
    def exact(cls, m: int) -> Process:
        """m waypoints passed exactly with their orientations, no tool limits (today's plan)."""
        return cls(np.zeros(m), np.full(m, np.inf), np.zeros(m), ToolLimits())

    @property
    def blended(self) -> bool:
        """Whether any inner waypoint is blended."""
        return bool(np.any(self.blend_radius[1:-1] > 0.0))

    @property
    def free_roll(self) -> bool:
        """Whether the rotation about the tool axis is free anywhere."""
        return bool(np.any(self.roll_tolerance > 0.0))

    @property
    def limits_tool(self) -> bool:
        """Whether the tool's motion is limited (a segment speed or a tool limit)."""
        return bool(np.any(np.isfinite(self.speed[:-1]))) or self.tool_limits.any

    def check(self, m: int) -> Process:
        """This process, checked for m waypoints.

        Raises:
            InvalidRequest: a wrong length, a negative radius, a speed <= 0, a tolerance
                outside [0, pi] or a tool limit <= 0, naming the waypoint and the field.
        """
        arrays = {}
        for name, lo, hi, lo_open in (("blend_radius", 0.0, math.inf, False),
                                      ("speed", 0.0, math.inf, True),
                                      ("roll_tolerance", 0.0, math.pi, False)):  # fmt: skip
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (m,):
                raise InvalidRequest(("waypoints",), f"{name} must have shape ({m},), "
                                                     f"got {a.shape}")  # fmt: skip
            field_name = "orientation_tolerance" if name == "roll_tolerance" else name
            for i in range(m):
                v = float(a[i])
                bad = np.isnan(v) or v < lo or v > hi or (lo_open and v <= lo)
                if bad or (name != "speed" and not np.isfinite(v)):
                    raise InvalidRequest(
                        ("waypoints", i, field_name),
                        f"waypoint {i}: {field_name} must be in "
                        f"{'(' if lo_open else '['}{lo:g}, {hi:g}], got {v:g}",
                        index=i,
                    )
            arrays[name] = a
        for key, value in self.tool_limits.as_dict().items():
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise InvalidRequest(("tool_limits", key),
                                     f"tool_limits.{key} must be > 0, got {value:g}")  # fmt: skip
        return Process(arrays["blend_radius"], arrays["speed"], arrays["roll_tolerance"],
                       self.tool_limits)  # fmt: skip


@dataclass(frozen=True)
class Start:
    """The state the trajectory starts from; its first sample equals it.

    Attributes:
        positions: Joint positions, shape (6,) [rad], within the joint limits.
        velocities: Joint velocities, shape (6,) [rad/s], within the velocity limits.
        accelerations: Joint accelerations, shape (6,) [rad/s^2], within the acceleration
            limits.
    """

    positions: FloatArray
    velocities: FloatArray = field(default_factory=lambda: np.zeros(6))
    accelerations: FloatArray = field(default_factory=lambda: np.zeros(6))

    @classmethod
    def at_rest(cls, positions: ArrayLike) -> Start:
        """At rest at the given positions (6,) [rad]."""
        return cls(np.asarray(positions, dtype=np.float64), np.zeros(6), np.zeros(6))

    @property
    def moving(self) -> bool:
        """Whether the start has a non-zero velocity or acceleration."""
        return bool(np.any(self.velocities != 0.0) or np.any(self.accelerations != 0.0))


@dataclass(frozen=True)
class SegmentSpeed:
    """The tool speed a plan reached on one segment, and what held it below the request.

    Attributes:
        segment: The segment, from request waypoint ``segment`` to ``segment + 1``.
        requested: The requested speed limit [m/s] (the segment's ``speed`` or the tool
            limit's ``linear_speed``, the smaller), None when neither is given.
        reached: The largest tool point speed on the segment [m/s].
        limited_by: When the requested speed is not reached (below 99 % of it): what
            limited it, "velocity", "acceleration" or "jerk" of a joint, or a tool limit
            ("linear_acceleration", "angular_speed", "angular_acceleration", "blend" for a
            segment that is all blend zone); None when it is reached or nothing is requested.
        joint: The joint (0-based) whose limit it is, None for a tool limit.
    """

    segment: int
    requested: float | None
    reached: float
    limited_by: str | None = None
    joint: int | None = None


@dataclass(frozen=True)
class BlendReport:
    """A blended corner.

    Attributes:
        waypoint: The request waypoint whose corner is blended.
        requested: The requested blend radius [m].
        radius: The radius used [m]: the requested one, or less where half of a neighbouring
            segment is shorter (with a warning).
        deviation: Distance of the planned path from the waypoint [m], <= radius.
    """

    waypoint: int
    requested: float
    radius: float
    deviation: float
