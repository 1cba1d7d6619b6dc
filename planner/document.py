"""The planned trajectory as a JSON document: the response of the service, the CLI's output file.

Three layouts: "columns" (``time_from_start`` (n,), ``positions``/``velocities``/
``accelerations`` as n rows of 6), "points" (trajectory_msgs/JointTrajectory-shaped points, time
in seconds) and "ros" (``trajectory``: exactly a ROS 2 ``trajectory_msgs/msg/JointTrajectory``
as rosbridge carries it in JSON, see :func:`joint_trajectory_message`). All hold, at the top
level, the process results: ``tool_speed`` (n,) [m/s], ``waypoint_rotations`` (m,) [rad],
``blend_deviations`` (m,) [m] (each empty when the plan did not give it), and the diagnostics'
``segment_speeds``, ``blends`` and ``tool_limits``.

Key order: the summary first. ``joint_names``, ``diagnostics`` and the per-waypoint values come
before the per-sample arrays, so that a person reading a response sees the summary without
scrolling past thousands of samples.

Numbers: every one is checked finite on the way out (a non-finite value is a bug, never
serialised), and ``-0.0`` is written as ``0.0``. Sample times are whole nanoseconds: the
planner's times rounded to 1 ns (``0.036``, not ``9 * 0.004 = 0.036000000000000004``), the
resolution of ROS's ``builtin_interfaces/Duration``; the diagnostics' ``duration`` likewise,
and a waypoint time that is a sample time (the ends) is written as that sample's.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from .process import BlendReport, SegmentSpeed
from .types import FloatArray, Loc, NonFiniteOutput, Trajectory

Layout = Literal["columns", "points", "ros"]
"""The trajectory layouts of :func:`trajectory_document`."""
LAYOUTS: tuple[str, ...] = Layout.__args__  # type: ignore[attr-defined]


def _finite_list(a: Any, loc: Loc) -> list:
    return _finite_array(a, loc).tolist()


def _finite(x: float, loc: Loc) -> float:
    if not math.isfinite(x):
        raise NonFiniteOutput(loc)
    return float(x) + 0.0  # -0.0 + 0.0 is +0.0 (IEEE 754 round to nearest)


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
    out["duration"] = round(out["duration"] * 1e9) / 1e9  # the last sample's time, in whole ns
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
    """``a`` as a new C-contiguous float64 array, checked finite, with no ``-0.0``."""
    arr = np.array(a, dtype=np.float64, order="C")
    if not np.isfinite(arr).all():
        raise NonFiniteOutput(loc)
    arr += 0.0  # -0.0 + 0.0 is +0.0: no "-0.0" in the JSON
    return arr


def sample_nanoseconds(times: Any) -> np.ndarray:
    """Sample times as whole nanoseconds, strictly increasing.

    Args:
        times: Sample times, shape (n,) [s], finite, strictly increasing from 0.

    Returns:
        ``round(t * 1e9)`` per sample, int64, shape (n,) [ns]; where two samples less than
        1 ns apart would round to the same nanosecond (a last step shorter than 1 ns), the
        later one is moved to 1 ns after the earlier, so that the times stay strictly
        increasing as a ROS controller requires.
    """
    ns = np.rint(np.asarray(times, dtype=np.float64) * 1e9).astype(np.int64)
    i = np.arange(ns.size, dtype=np.int64)
    # The least strictly increasing sequence >= ns: i + max_{j <= i} (ns_j - j); ns itself
    # when it already increases by at least 1 ns per sample.
    return i + np.maximum.accumulate(ns - i) if ns.size else ns


def _duration(ns: int) -> dict[str, int]:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def joint_trajectory_message(
    joint_names: Any, ns: np.ndarray, q: FloatArray, v: FloatArray, a: FloatArray
) -> dict[str, Any]:
    """A ROS 2 ``trajectory_msgs/msg/JointTrajectory`` in JSON, as rosbridge carries it.

    ``header.stamp`` is zero (a controller starts a trajectory stamped 0 on receipt) and
    ``header.frame_id`` empty (joint space has no frame); every point's ``effort`` is empty
    (the plan does not compute efforts). Per point, ``positions``, ``velocities`` and
    ``accelerations`` are the rows of ``q``, ``v``, ``a`` (numpy rows, see
    :func:`trajectory_document`) and ``time_from_start`` is ``{"sec", "nanosec"}``
    (``builtin_interfaces/msg/Duration``, ``0 <= nanosec < 1e9``).

    Args:
        joint_names: Six joint names.
        ns: Sample times, shape (n,) [ns] (:func:`sample_nanoseconds`).
        q: Positions, shape (n, 6) [rad].
        v: Velocities, shape (n, 6) [rad/s].
        a: Accelerations, shape (n, 6) [rad/s^2].
    """
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(joint_names),
        "points": [
            {"positions": qi, "velocities": vi, "accelerations": ai, "effort": [],
             "time_from_start": _duration(ti)}
            for ti, qi, vi, ai in zip(ns.tolist(), q, v, a, strict=True)
        ],
    }  # fmt: skip


def trajectory_document(traj: Trajectory, layout: str = "columns") -> dict[str, Any]:
    """The trajectory as JSON-ready values, its sample arrays kept as numpy arrays.

    The same document as :func:`trajectory_to_dict`, except that ``time_from_start`` (n,),
    ``positions``, ``velocities``, ``accelerations`` (n, 6) (in the points and ros layouts,
    each point's three vectors) and ``tool_speed`` (n,) are C-contiguous float64 arrays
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
    ns = sample_nanoseconds(t)
    t_exact, t = t, ns / 1e9  # the nearest float to each whole nanosecond: prints as "0.036"
    # The summary first (the module docstring): small values, then the per-sample arrays.
    out: dict[str, Any] = {"joint_names": list(traj.joint_names)}
    out["diagnostics"] = diagnostics_to_dict(traj)
    # A waypoint time that is a sample's time (the ends) is written as that sample's, so that
    # they stay equal; the others are left as they are (a moment between samples, exact).
    wt = _finite_array(traj.waypoint_times, ("waypoint_times",))
    at = np.clip(np.searchsorted(t_exact, wt), 0, max(t.size - 1, 0))
    if t.size:
        wt = np.where(t_exact[at] == wt, t[at], wt)
    out["waypoint_times"] = wt.tolist()
    out["waypoint_positions"] = _finite_list(traj.waypoint_positions, ("waypoint_positions",))
    out["branches"] = [int(b) for b in traj.branches]
    out["start"] = q[0].tolist() if q.shape[0] else None
    out["waypoint_rotations"] = _finite_list(traj.waypoint_rolls, ("waypoint_rotations",))
    out["blend_deviations"] = _finite_list(traj.blend_deviations, ("blend_deviations",))
    if layout == "columns":
        out.update(time_from_start=t, positions=q, velocities=v, accelerations=a)
    elif layout == "points":
        out["points"] = [
            {"positions": qi, "velocities": vi, "accelerations": ai, "time_from_start": ti}
            for ti, qi, vi, ai in zip(t.tolist(), q, v, a, strict=True)
        ]
    else:
        out["trajectory"] = joint_trajectory_message(traj.joint_names, ns, q, v, a)
    out["tool_speed"] = _finite_array(traj.tool_speeds, ("tool_speed",))
    return out


def trajectory_to_dict(traj: Trajectory, layout: str = "columns") -> dict[str, Any]:
    """The trajectory as JSON-ready values.

    Args:
        traj: A planned trajectory.
        layout: "columns": ``time_from_start`` (n,) and ``positions``/``velocities``/
            ``accelerations`` as n rows of 6 (about 10x cheaper to build); "points": a list of
            ``{"positions", "velocities", "accelerations", "time_from_start"}`` as in
            trajectory_msgs/JointTrajectory; "ros": ``trajectory``, a ROS 2
            ``trajectory_msgs/msg/JointTrajectory`` (:func:`joint_trajectory_message`).

    Returns:
        A dict with, in this order, the summary: ``joint_names``, ``diagnostics`` (with
        ``segment_speeds``, ``blends``, ``tool_limits``), ``waypoint_times``,
        ``waypoint_positions``, ``branches``, ``start`` (the configuration it starts from),
        ``waypoint_rotations`` (m,) [rad], ``blend_deviations`` (m,) [m]; then the samples
        of the layout and ``tool_speed`` (n,) [m/s]: the document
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
        points = out["points"] if layout == "points" else out["trajectory"]["points"]
        for point in points:
            for key in ("positions", "velocities", "accelerations"):
                point[key] = point[key].tolist()
    return out
