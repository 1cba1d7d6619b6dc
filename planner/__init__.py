"""Cartesian tool paths to smooth, time-parameterised joint trajectories.

Architecture. The package holds the path planner: ``plan`` and its stages, one module each, in
pipeline order:

- ``path``: Cartesian path sampling (lines, slerps, and ``blend``'s curves at blended
  corners) and the path's geometry (deviation, with the roll about the tool axis).
- ``redundancy``: a free roll about the tool axis (a scalar redundancy per sample, the
  protocol a seventh joint reuses), chosen with the branch by the ladder DP and refined.
- ``ik_along_path``: hiika's IK of every sample, singular samples reseeded; branch selection
  with its failures placed on the request's waypoints: ``ladder`` (the candidates: in-limit
  solutions and their 2*pi copies), ``step_costs`` (the costs, defined once: names, functions,
  descriptions), ``selection`` (Descartes' ladder DP over them, and greedy for comparison).
- ``precision``: MoveIt's midpoint check and bisection before timing, and the deviation of the
  timed samples from the path after it.
- ``motion``: the timed motion (an approach move, then the timed path) and its verification.
- ``timing``: ``time_parameterize`` (joint path -> TOPP-RA -> time-law stage), the approach
  move, joining; ``joint_path`` (the quintic path p(s) within the position limits), ``topp``
  (TOPP-RA, with ``tool_limits``' Cartesian speed and acceleration constraints),
  ``time_law`` (the jerk-limited time law, from ``smoothed_law`` and ``time_warp``),
  ``ruckig_move`` (Ruckig's state-to-state move).
- ``diagnostics``: utilisation, deviation, duration ratio, singularity warnings; the tool speed
  per sample, the roll and blend deviation per waypoint, the segment speeds.
- ``plan``: the pipeline itself; ``request``: the request document's one schema (pydantic) and
  its conversion to plan() arguments, built from ``poses`` (the strict base model, poses as
  named fields), ``robot_model`` (a preset name or an inline arm) and ``process_request`` (the
  waypoints' blends, speeds and roll tolerances, tool limits, the start state);
  ``document``: the trajectory out as JSON; ``process``: the process values every stage reads
  (:class:`Process`, :class:`Start`, :class:`ToolLimits`, and the reports
  :class:`SegmentSpeed`, :class:`BlendReport`); ``types``: values and errors.

It imports only hiika's public names, numpy, scipy and pydantic (the request schema); toppra
only in ``topp`` and ruckig only in ``ruckig_move``, whose types and errors never leave them.
Never fastapi or the environment.

Public names: :func:`plan` (sample -> IK -> branch selection -> precision check -> TOPP-RA ->
jerk limiting -> verification), the JSON edge (:class:`PlanRequest`, the one schema of the
request document; :func:`parse_request` from a document to :class:`PlanArguments`;
:func:`trajectory_to_dict`), the value types (:class:`PlanOptions`, :class:`Limits`,
:class:`Process`, :class:`Start`, :class:`ToolLimits`, :class:`Trajectory`,
:class:`Diagnostics`) and the errors (:class:`PlanningError` and its
subclasses, whose indices are request waypoint indices and whose locations are tuples into the
request; :class:`DeadlineExceeded` names the stage of :data:`DEADLINE_STAGES` a deadline passed
in).
"""

from .document import LAYOUTS, Layout, trajectory_document, trajectory_to_dict
from .plan import plan
from .process import BlendReport, Process, SegmentSpeed, Start, ToolLimits
from .request import (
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
    PlanArguments,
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
    parse_request,
    plan_arguments,
    pose_matrices,
    pose_to_dict,
    robot_error_loc,
    validate_request,
)
from .types import (
    DEADLINE_STAGES,
    DeadlineExceeded,
    Diagnostics,
    Discontinuity,
    IKRefused,
    InvalidRequest,
    Limits,
    NonFiniteOutput,
    PlanningError,
    PlanOptions,
    TimingError,
    Trajectory,
    UnreachableWaypoint,
    format_loc,
)

__all__ = [
    "format_loc",
    "BlendReport",
    "BranchOptions",
    "DEADLINE_STAGES",
    "DHTable",
    "DeadlineExceeded",
    "Diagnostics",
    "Discontinuity",
    "DocumentModel",
    "Flange",
    "IKMethod",
    "IKRefused",
    "Interpolation",
    "InvalidRequest",
    "LAYOUTS",
    "Layout",
    "Limits",
    "Matrix4",
    "NonFiniteOutput",
    "Orientation",
    "OrientationTolerance",
    "PlanArguments",
    "PlanLimits",
    "PlanOptions",
    "PlanRequest",
    "PlanningError",
    "Pose",
    "Position",
    "Process",
    "QUATERNION_NORM_TOLERANCE",
    "RobotLimits",
    "RobotModel",
    "RobotRef",
    "SegmentSpeed",
    "Start",
    "StartState",
    "TimingError",
    "ToolLimits",
    "ToolLimitsModel",
    "Trajectory",
    "UnreachableWaypoint",
    "Vec6",
    "Waypoint",
    "parse_request",
    "plan",
    "plan_arguments",
    "pose_matrices",
    "pose_to_dict",
    "robot_error_loc",
    "trajectory_document",
    "trajectory_to_dict",
    "validate_request",
]
