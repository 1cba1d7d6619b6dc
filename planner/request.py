"""The request JSON (as plain dicts) in, plan() arguments out; the trajectory back out as JSON.

The HTTP service takes the very same JSON, so every error names the field at fault the way a
validation error's ``loc`` does: ``InvalidRequest(field="waypoints[3].orientation", index=3)``.
Quaternions exist only here, as named fields ``{"w", "x", "y", "z"}``. No pydantic: the planner
must not depend on the service's libraries.

Request layout (SI units; optional keys in brackets)::

    {"robot": "paper-arm" | {inline model, see below},
     ["start": {"positions": [6 numbers]}],
     "waypoints": [{"position": {"x", "y", "z"}, "orientation": {"w", "x", "y", "z"}}, ...],
     ["interpolation": {"densify", "max_step_translation", "max_step_rotation",
                        "precision", "precision_rotation"}],
     ["branch": {"jump_threshold", "cost": "time" | "l2", "weights": [6]}],
     ["limits": {"velocity": [6], "acceleration": [6], "jerk": [6],
                 "velocity_scale", "acceleration_scale", "jerk_scale"}],
     ["sample_period": 0.004], ["ik_method": "hiika"],
     ["layout": "columns" | "points"], ["deadline_s": 10.0]}   (the last two: for the service)

An inline model: ``{"name", "dh": {"a", "alpha", "d", "theta_offset"},
"flange": {"a", "alpha", "d", "theta"}, "limits": {"position": [[lo, hi] x 6], "velocity",
"acceleration", "jerk"}, ["T_world_base": 4x4], ["T_flange_tool": 4x4], ["joint_names"],
["description"]}`` in radians and metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from hiika import (
    HiikaError,
    InvalidRobot,
    Robot,
    UnknownRobot,
    load_robot,
    quaternions_to_matrices,
    robot_from_dict,
)

from .selection import COSTS
from .types import FloatArray, InvalidRequest, Limits, PlanningError, PlanOptions, Trajectory

#: A quaternion whose norm differs from 1 by more than this is rejected, not normalised: CAM
#: tools emit unnormalised quaternions that would silently move the robot to a different pose.
QUATERNION_NORM_TOLERANCE = 1e-3

IK_METHODS = ("hiika", "analytic", "paper")

#: Bounds on the output sample period [s]; controllers want at least 1 ms between points but a
#: finer grid is useful for checking, so 0.1 ms is the floor.
SAMPLE_PERIOD_RANGE = (1e-4, 1.0)

_TOP_KEYS = {
    "robot", "start", "waypoints", "interpolation", "branch", "limits", "sample_period",
    "ik_method", "layout", "deadline_s",
}  # fmt: skip
#: Keys for the HTTP service (output layout, deadline): checked here so that one request file
#: serves both the CLI and the service, otherwise ignored by plan().
LAYOUTS = ("columns", "points")
_ROBOT_KEYS = {
    "name", "dh", "flange", "limits", "T_world_base", "T_flange_tool", "joint_names",
    "description",
}  # fmt: skip


@dataclass(frozen=True)
class PlanRequest:
    """The arguments of :func:`planner.plan` parsed from a request.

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


def _object(value: Any, field: str, allowed: set[str], required: tuple[str, ...] = ()) -> dict:
    if not isinstance(value, dict):
        raise InvalidRequest(field or "request", f"{field or 'request'} must be an object")
    unknown = sorted(set(value) - allowed)
    if unknown:
        where = f"{field}.{unknown[0]}" if field else unknown[0]
        raise InvalidRequest(where, f"unknown key {unknown[0]!r}; allowed: {sorted(allowed)}")
    for key in required:
        if key not in value:
            where = f"{field}.{key}" if field else key
            raise InvalidRequest(where, f"{where} is required")
    return value


def _number(value: Any, field: str, *, index: int | None = None) -> float:
    # bool is an int in Python; JSON's false must not pass as 0.0.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidRequest(field, f"{field} must be a number", index=index)
    x = float(value)
    if not math.isfinite(x):
        raise InvalidRequest(field, f"{field} must be finite", index=index)
    return x


def _positive(value: Any, field: str, *, at_most: float | None = None) -> float:
    x = _number(value, field)
    if x <= 0.0 or (at_most is not None and x > at_most):
        bound = f"in (0, {at_most:g}]" if at_most is not None else "> 0"
        raise InvalidRequest(field, f"{field} must be {bound}, got {x:g}")
    return x


def _vector(value: Any, field: str, n: int = 6, *, positive: bool = False) -> FloatArray:
    if not isinstance(value, list) or len(value) != n:
        raise InvalidRequest(field, f"{field} must be a list of {n} numbers")
    f = _positive if positive else _number
    return np.array([f(v, f"{field}[{i}]") for i, v in enumerate(value)])


def _matrix(value: Any, field: str) -> FloatArray:
    if not isinstance(value, list) or len(value) != 4:
        raise InvalidRequest(field, f"{field} must be a 4x4 matrix (a list of 4 rows)")
    return np.stack([_vector(row, f"{field}[{i}]", 4) for i, row in enumerate(value)])


def _string(value: Any, field: str, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise InvalidRequest(field, f"{field} must be one of {list(choices)}, got {value!r}")
    return value


def _boolean(value: Any, field: str) -> bool:
    if not isinstance(value, bool):
        raise InvalidRequest(field, f"{field} must be true or false")
    return value


def quaternion_to_matrix(w: float, x: float, y: float, z: float) -> FloatArray:
    """Rotation matrix, shape (3, 3), of a unit quaternion (w, x, y, z)."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quaternion(R: FloatArray) -> dict[str, float]:
    """Named unit quaternion ``{"w", "x", "y", "z"}`` (w >= 0) of a rotation matrix (3, 3)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat()
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    return {"w": float(w), "x": float(x), "y": float(y), "z": float(z)}


def pose_to_dict(T: FloatArray) -> dict[str, dict[str, float]]:
    """A waypoint in the request layout from a pose (4, 4) [m]."""
    p = np.asarray(T, dtype=np.float64)[:3, 3]
    return {
        "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
        "orientation": matrix_to_quaternion(np.asarray(T)[:3, :3]),
    }


_WAYPOINT_PARTS = (("position", ("x", "y", "z")), ("orientation", ("w", "x", "y", "z")))


def _waypoint(value: Any, i: int) -> tuple[float, ...]:
    """Checks waypoint i; returns x, y, z and the normalised quaternion w, x, y, z."""
    field = f"waypoints[{i}]"
    if not isinstance(value, dict):
        raise InvalidRequest(field, f"{field} must be an object", index=i)
    if len(value) != 2 or "position" not in value or "orientation" not in value:
        unknown = sorted(set(value) - {"position", "orientation"})
        if unknown:
            raise InvalidRequest(f"{field}.{unknown[0]}", f"unknown key {unknown[0]!r}", index=i)
    out: list[float] = []
    for key, names in _WAYPOINT_PARTS:
        sub = value.get(key)
        if not isinstance(sub, dict):
            raise InvalidRequest(f"{field}.{key}", f"{field}.{key} is required (an object)",
                                 index=i)  # fmt: skip
        if len(sub) != len(names) or any(name not in sub for name in names):
            extra = sorted(set(sub) - set(names))
            if extra:
                raise InvalidRequest(f"{field}.{key}.{extra[0]}", f"unknown key {extra[0]!r}",
                                     index=i)  # fmt: skip
            for name in names:
                if name not in sub:
                    raise InvalidRequest(f"{field}.{key}.{name}",
                                         f"{field}.{key}.{name} is required", index=i)  # fmt: skip
        nums = [sub[name] for name in names]
        if not all(type(v) is float and math.isfinite(v) for v in nums):
            nums = [_number(sub[name], f"{field}.{key}.{name}", index=i) for name in names]
        if key == "position":
            out += nums
        else:
            norm = math.sqrt(sum(v * v for v in nums))
            if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
                raise InvalidRequest(
                    f"{field}.orientation",
                    f"{field}.orientation is not a unit quaternion (norm {norm:.6g}; allowed "
                    f"|norm - 1| <= {QUATERNION_NORM_TOLERANCE:g})",
                    index=i,
                )
            out += [v / norm for v in nums]
    return tuple(out)


def _waypoint_matrices(values: list[tuple[float, ...]]) -> FloatArray:
    """Poses (m, 4, 4) from rows of x, y, z, w, qx, qy, qz (see :func:`_waypoint`).

    The same arithmetic as :func:`quaternion_to_matrix`, element by element on arrays, so the
    matrices are bit for bit those of the scalar function.
    """
    if not values:
        return np.zeros((0, 4, 4))
    px, py, pz, w, x, y, z = np.array(values, dtype=np.float64).T
    T = np.zeros((len(values), 4, 4))
    T[:, :3, :3] = quaternions_to_matrices(w, x, y, z)
    T[:, 0, 3], T[:, 1, 3], T[:, 2, 3] = px, py, pz
    T[:, 3, 3] = 1.0
    return T


@lru_cache(maxsize=32)
def _preset(name: str) -> Robot:
    """A preset, loaded once per process (a Robot is immutable: frozen, read-only arrays)."""
    return load_robot(name)


def _robot(value: Any) -> Robot:
    if isinstance(value, str):
        try:
            return _preset(value)
        except UnknownRobot as err:
            raise InvalidRequest("robot", str(err)) from err
    data = _object(value, "robot", _ROBOT_KEYS, ("dh", "flange", "limits"))
    dh = _object(data["dh"], "robot.dh", {"a", "alpha", "d", "theta_offset"}, ("a", "alpha", "d"))
    for key, v in dh.items():
        _vector(v, f"robot.dh.{key}")
    fl = _object(data["flange"], "robot.flange", {"a", "alpha", "d", "theta"}, ("alpha", "theta"))
    for key, v in fl.items():
        _number(v, f"robot.flange.{key}")
    lim = _object(
        data["limits"], "robot.limits", {"position", "velocity", "acceleration", "jerk"},
        ("position", "velocity", "acceleration", "jerk"),
    )  # fmt: skip
    pos = lim["position"]
    if not isinstance(pos, list) or len(pos) != 6:
        raise InvalidRequest("robot.limits.position", "robot.limits.position must be 6 [lo, hi]")
    for i, row in enumerate(pos):
        _vector(row, f"robot.limits.position[{i}]", 2)
    for key in ("velocity", "acceleration", "jerk"):
        _vector(lim[key], f"robot.limits.{key}", positive=True)
    for key in ("T_world_base", "T_flange_tool"):
        if key in data:
            _matrix(data[key], f"robot.{key}")
    if "name" in data and not isinstance(data["name"], str):
        raise InvalidRequest("robot.name", "robot.name must be a string")
    if "joint_names" in data and not (
        isinstance(data["joint_names"], list)
        and len(data["joint_names"]) == 6
        and all(isinstance(s, str) for s in data["joint_names"])
    ):
        raise InvalidRequest("robot.joint_names", "robot.joint_names must be 6 strings")
    try:
        return robot_from_dict(data)
    except InvalidRobot as err:
        raise InvalidRequest(f"robot.{err.field}", str(err)) from err
    except HiikaError as err:
        raise InvalidRequest("robot", str(err)) from err


def parse_request(data: Any) -> PlanRequest:
    """Parse a request (the decoded JSON) into the arguments of :func:`planner.plan`.

    Raises:
        InvalidRequest: naming the field (``"waypoints[3].orientation"``, ``"limits.jerk[2]"``)
            and, for a waypoint, its index: unknown keys, missing keys, wrong types, booleans or
            non-finite values where numbers belong, non-unit quaternions, limits <= 0, scale
            factors outside (0, 1].
    """
    req = _object(data, "", _TOP_KEYS, ("robot", "waypoints"))
    if "layout" in req:
        _string(req["layout"], "layout", LAYOUTS)
    if "deadline_s" in req:
        _positive(req["deadline_s"], "deadline_s")
    robot = _robot(req["robot"])
    wps = req["waypoints"]
    if not isinstance(wps, list):
        raise InvalidRequest("waypoints", "waypoints must be a list")
    waypoints = _waypoint_matrices([_waypoint(w, i) for i, w in enumerate(wps)])
    start = None
    if "start" in req and req["start"] is not None:
        s = _object(req["start"], "start", {"positions"}, ("positions",))
        start = _vector(s["positions"], "start.positions")

    opts: dict[str, Any] = {}
    interp = _object(
        req.get("interpolation", {}), "interpolation",
        {"densify", "max_step_translation", "max_step_rotation", "precision",
         "precision_rotation"},
    )  # fmt: skip
    for key, v in interp.items():
        if key == "densify":
            opts[key] = _boolean(v, "interpolation.densify")
        else:
            opts[key] = _positive(v, f"interpolation.{key}")
    branch = _object(req.get("branch", {}), "branch", {"jump_threshold", "cost", "weights"})
    if "jump_threshold" in branch:
        opts["jump_threshold"] = _positive(branch["jump_threshold"], "branch.jump_threshold")
    if "cost" in branch:
        opts["cost"] = _string(branch["cost"], "branch.cost", COSTS)
    if "weights" in branch:
        opts["weights"] = tuple(_vector(branch["weights"], "branch.weights", positive=True))
    lim = _object(
        req.get("limits", {}), "limits",
        {"velocity", "acceleration", "jerk", "velocity_scale", "acceleration_scale", "jerk_scale"},
    )  # fmt: skip
    for key in ("velocity_scale", "acceleration_scale", "jerk_scale"):
        if key in lim:
            opts[key] = _positive(lim[key], f"limits.{key}", at_most=1.0)
    limits = None
    if any(k in lim for k in ("velocity", "acceleration", "jerk")):
        limits = Limits(
            q_min=robot.q_min.copy(),
            q_max=robot.q_max.copy(),
            v_max=_vector(lim["velocity"], "limits.velocity", positive=True)
            if "velocity" in lim else robot.v_max.copy(),
            a_max=_vector(lim["acceleration"], "limits.acceleration", positive=True)
            if "acceleration" in lim else robot.a_max.copy(),
            j_max=_vector(lim["jerk"], "limits.jerk", positive=True)
            if "jerk" in lim else robot.j_max.copy(),
        )  # fmt: skip
    if "sample_period" in req:
        lo, hi = SAMPLE_PERIOD_RANGE
        dt = _number(req["sample_period"], "sample_period")
        if not lo <= dt <= hi:
            raise InvalidRequest("sample_period", f"sample_period must be in [{lo:g}, {hi:g}] s")
        opts["sample_period"] = dt
    if "ik_method" in req:
        opts["ik_method"] = _string(req["ik_method"], "ik_method", IK_METHODS)
    return PlanRequest(robot, waypoints, start, PlanOptions(**opts), limits)


def _finite_list(a: Any, field: str) -> list:
    arr = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise PlanningError(f"non-finite value in output field {field}", field=field,
                            reason="non_finite_output")  # fmt: skip
    return arr.tolist()


def _finite(x: float, field: str) -> float:
    if not math.isfinite(x):
        raise PlanningError(f"non-finite value in output field {field}", field=field,
                            reason="non_finite_output")  # fmt: skip
    return float(x)


def diagnostics_to_dict(traj: Trajectory) -> dict[str, Any]:
    """The trajectory's diagnostics as JSON-ready values (finite numbers only)."""
    d = traj.diagnostics
    return {
        "stage_times": {k: _finite(v, f"diagnostics.stage_times.{k}")
                        for k, v in d.stage_times.items()},
        "utilisation": {k: _finite_list(v, f"diagnostics.utilisation.{k}")
                        for k, v in d.utilisation.items()},
        "max_deviation_position": _finite(d.max_deviation_position, "max_deviation_position"),
        "max_deviation_rotation": _finite(d.max_deviation_rotation, "max_deviation_rotation"),
        "duration": _finite(d.duration, "duration"),
        "time_optimal_duration": _finite(d.time_optimal_duration, "time_optimal_duration"),
        "duration_ratio": _finite(d.duration_ratio, "duration_ratio"),
        "path_samples": int(d.path_samples),
        "warnings": list(d.warnings),
    }  # fmt: skip


def _finite_array(a: Any, field: str) -> FloatArray:
    """``a`` as a C-contiguous float64 array, checked finite."""
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if not np.isfinite(arr).all():
        raise PlanningError(f"non-finite value in output field {field}", field=field,
                            reason="non_finite_output")  # fmt: skip
    return arr


def trajectory_document(traj: Trajectory, layout: str = "columns") -> dict[str, Any]:
    """The trajectory as JSON-ready values, its sample arrays kept as numpy arrays.

    The same document as :func:`trajectory_to_dict`, except that ``time_from_start`` (n,),
    ``positions``, ``velocities``, ``accelerations`` (n, 6) (in the points layout, each
    point's three vectors) are C-contiguous float64 arrays
    instead of lists of floats, for a serialiser that writes numpy arrays directly (orjson's
    ``OPT_SERIALIZE_NUMPY``): building ~20,000 Python floats costs more than the JSON itself.

    Raises:
        ValueError: unknown layout.
        PlanningError: a non-finite number in the output (a bug: it is never serialised).
    """
    if layout not in ("columns", "points"):
        raise ValueError(f"unknown layout {layout!r}; expected 'columns' or 'points'")
    t = _finite_array(traj.times, "time_from_start")
    q = _finite_array(traj.positions, "positions")
    v = _finite_array(traj.velocities, "velocities")
    a = _finite_array(traj.accelerations, "accelerations")
    out: dict[str, Any] = {"joint_names": list(traj.joint_names)}
    if layout == "columns":
        out.update(time_from_start=t, positions=q, velocities=v, accelerations=a)
    else:
        out["points"] = [
            {"positions": qi, "velocities": vi, "accelerations": ai, "time_from_start": ti}
            for ti, qi, vi, ai in zip(t.tolist(), q, v, a, strict=True)
        ]
    out["waypoint_times"] = _finite_list(traj.waypoint_times, "waypoint_times")
    out["waypoint_positions"] = _finite_list(traj.waypoint_positions, "waypoint_positions")
    out["branches"] = [int(b) for b in traj.branches]
    out["start"] = q[0].tolist() if q.shape[0] else None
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
        ``branches``, ``start`` (the configuration it starts from) and ``diagnostics``: the
        document of :func:`trajectory_document` with every array as (nested) lists.

    Raises:
        ValueError: unknown layout.
        PlanningError: a non-finite number in the output (a bug: it is never serialised).
    """
    out = trajectory_document(traj, layout)
    if layout == "columns":
        for key in ("time_from_start", "positions", "velocities", "accelerations"):
            out[key] = out[key].tolist()
    else:
        for point in out["points"]:
            for key in ("positions", "velocities", "accelerations"):
                point[key] = point[key].tolist()
    return out
