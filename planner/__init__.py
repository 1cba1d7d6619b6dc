"""Cartesian tool paths to smooth, time-parameterised joint trajectories.

Public names: :func:`plan` (sample -> IK -> branch selection -> precision check -> TOPP-RA ->
jerk limiting), :func:`parse_request` and :func:`trajectory_to_dict` (the JSON edge), the value
types (:class:`PlanOptions`, :class:`Limits`, :class:`Trajectory`, :class:`Diagnostics`) and the
errors (:class:`PlanningError` and its subclasses, whose indices are request waypoint indices;
:class:`DeadlineExceeded` names the stage of :data:`DEADLINE_STAGES` a deadline passed in).
"""

from .plan import plan
from .request import PlanRequest, parse_request, trajectory_to_dict
from .types import (
    DEADLINE_STAGES,
    DeadlineExceeded,
    Diagnostics,
    Discontinuity,
    InvalidRequest,
    Limits,
    PlanningError,
    PlanOptions,
    TimingError,
    Trajectory,
    UnreachableWaypoint,
)

__all__ = [
    "DEADLINE_STAGES",
    "DeadlineExceeded",
    "Diagnostics",
    "Discontinuity",
    "InvalidRequest",
    "Limits",
    "PlanOptions",
    "PlanRequest",
    "PlanningError",
    "TimingError",
    "Trajectory",
    "UnreachableWaypoint",
    "parse_request",
    "plan",
    "trajectory_to_dict",
]
