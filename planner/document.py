"""The planned trajectory as a JSON document: the response of the service, the CLI's output file.

Two layouts: "columns" (``time_from_start`` (n,), ``positions``/``velocities``/
``accelerations`` as n rows of 6) and "points" (trajectory_msgs/JointTrajectory-shaped points).
Both hold, at the top level, the process results: ``tool_speed`` (n,) [m/s],
``waypoint_rotations`` (m,) [rad], ``blend_deviations`` (m,) [m] (each empty when the plan did
not give it), and the diagnostics' ``segment_speeds``, ``blends`` and ``tool_limits``.
Every number is checked finite on the way out: a non-finite value is a bug, never serialised.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from .process import BlendReport, SegmentSpeed
from .types import FloatArray, Loc, NonFiniteOutput, Trajectory

Layout = Literal["columns", "points"]
"""The trajectory layouts of :func:`trajectory_document`."""
LAYOUTS: tuple[str, ...] = Layout.__args__  # type: ignore[attr-defined]


def _finite_list(a: Any, loc: Loc) -> list:
    arr = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise NonFiniteOutput(loc)
    return arr.tolist()


def _finite(x: float, loc: Loc) -> float:
    if not math.isfinite(x):
        raise NonFiniteOutput(loc)
    return float(x)


def diagnostics_to_dict(traj: Trajectory) -> dict[str, Any]:
    """The trajectory's diagnostics as JSON-ready values (finite numbers only)."""
    d = traj.diagnostics
    out: dict[str, Any] = {
        "stage_times": {k: _finite(v, ("diagnostics", "stage_times", k))
                        for k, v in d.stage_times.items()},
        "utilisation": {k: _finite_list(v, ("diagnostics", "utilisation", k))
                        for k, v in d.utilisation.items()},
    }  # fmt: skip
    for key in ("max_deviation_position", "max_deviation_rotation", "duration",
                "time_optimal_duration", "duration_ratio"):  # fmt: skip
        out[key] = _finite(getattr(d, key), ("diagnostics", key))
    out["path_samples"] = int(d.path_samples)
    out["warnings"] = list(d.warnings)
    out["segment_speeds"] = [_segment_speed(s, ("diagnostics", "segment_speeds", i))
                             for i, s in enumerate(d.segment_speeds)]  # fmt: skip
    out["blends"] = [_blend(b, ("diagnostics", "blends", i)) for i, b in enumerate(d.blends)]
    out["tool_limits"] = {k: _optional(v, ("diagnostics", "tool_limits", k))
                          for k, v in d.tool_limits.as_dict().items()}  # fmt: skip
    return out


def _optional(x: float | None, loc: Loc) -> float | None:
    return None if x is None else _finite(x, loc)


def _segment_speed(s: SegmentSpeed, loc: Loc) -> dict[str, Any]:
    return {
        "segment": int(s.segment),
        "requested": _optional(s.requested, (*loc, "requested")),
        "reached": _finite(s.reached, (*loc, "reached")),
        "limited_by": None if s.limited_by is None else str(s.limited_by),
        "joint": None if s.joint is None else int(s.joint),
    }


def _blend(b: BlendReport, loc: Loc) -> dict[str, Any]:
    return {
        "waypoint": int(b.waypoint),
        "requested": _finite(b.requested, (*loc, "requested")),
        "radius": _finite(b.radius, (*loc, "radius")),
        "deviation": _finite(b.deviation, (*loc, "deviation")),
    }


def _finite_array(a: Any, loc: Loc) -> FloatArray:
    """``a`` as a C-contiguous float64 array, checked finite."""
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if not np.isfinite(arr).all():
        raise NonFiniteOutput(loc)
    return arr


def trajectory_document(traj: Trajectory, layout: str = "columns") -> dict[str, Any]:
    """The trajectory as JSON-ready values, its sample arrays kept as numpy arrays.

    The same document as :func:`trajectory_to_dict`, except that ``time_from_start`` (n,),
    ``positions``, ``velocities``, ``accelerations`` (n, 6) (in the points layout, each
    point's three vectors) and ``tool_speed`` (n,) are C-contiguous float64 arrays
    instead of lists of floats, for a serialiser that writes numpy arrays directly (orjson's
    ``OPT_SERIALIZE_NUMPY``): building ~20,000 Python floats costs more than the JSON itself.

    Raises:
        ValueError: unknown layout.
        NonFiniteOutput: a non-finite number in the output (a bug: it is never serialised).
    """
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}; expected one of {list(LAYOUTS)}")
    t = _finite_array(traj.times, ("time_from_start",))
    q = _finite_array(traj.positions, ("positions",))
    v = _finite_array(traj.velocities, ("velocities",))
    a = _finite_array(traj.accelerations, ("accelerations",))
    out: dict[str, Any] = {"joint_names": list(traj.joint_names)}
    if layout == "columns":
        out.update(time_from_start=t, positions=q, velocities=v, accelerations=a)
    else:
        out["points"] = [
            {"positions": qi, "velocities": vi, "accelerations": ai, "time_from_start": ti}
            for ti, qi, vi, ai in zip(t.tolist(), q, v, a, strict=True)
        ]
    out["waypoint_times"] = _finite_list(traj.waypoint_times, ("waypoint_times",))
    out["waypoint_positions"] = _finite_list(traj.waypoint_positions, ("waypoint_positions",))
    out["branches"] = [int(b) for b in traj.branches]
    out["start"] = q[0].tolist() if q.shape[0] else None
    out["tool_speed"] = _finite_array(traj.tool_speeds, ("tool_speed",))
    out["waypoint_rotations"] = _finite_list(traj.waypoint_rolls, ("waypoint_rotations",))
    out["blend_deviations"] = _finite_list(traj.blend_deviations, ("blend_deviations",))
    out["diagnostics"] = diagnostics_to_dict(traj)
    return out


def trajectory_to_dict(traj: Trajectory, layout: str = "columns") -> dict[str, Any]:
    """The trajectory as JSON-ready values.

    Args:
        traj: A planned trajectory.
        layout: "columns": ``time_from_start`` (n,) and ``positions``/``velocities``/
            ``accelerations`` as n rows of 6 (about 10x cheaper to build); "points": a list of
            ``{"positions", "velocities", "accelerations", "time_from_start"}`` as in
            trajectory_msgs/JointTrajectory.

    Returns:
        A dict with ``joint_names``, the samples, ``waypoint_times``, ``waypoint_positions``,
        ``branches``, ``start`` (the configuration it starts from), ``tool_speed`` (n,)
        [m/s], ``waypoint_rotations`` (m,) [rad], ``blend_deviations`` (m,) [m] and
        ``diagnostics`` (with ``segment_speeds``, ``blends``, ``tool_limits``): the document
        of :func:`trajectory_document` with every array as (nested) lists.

    Raises:
        ValueError: unknown layout.
        NonFiniteOutput: a non-finite number in the output (a bug: it is never serialised).
    """
    out = trajectory_document(traj, layout)
    out["tool_speed"] = out["tool_speed"].tolist()
    if layout == "columns":
        for key in ("time_from_start", "positions", "velocities", "accelerations"):
            out[key] = out[key].tolist()
    else:
        for point in out["points"]:
            for key in ("positions", "velocities", "accelerations"):
                point[key] = point[key].tolist()
    return out
