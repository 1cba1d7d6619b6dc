"""Work done in the pool's processes: planning and batch IK.

Everything here runs in a spawned process, takes and returns picklable values, and never lets a
domain exception cross the process boundary (their constructors take more than the message, so
they do not unpickle): failures come back as :class:`api.errors.Problem` values. Results come
back as JSON bytes already checked against the response model, so that the output check and
the serialisation cost nothing on the event loop, and one bytes object is all that crosses the
process boundary.

A plan's samples (about 20,000 floats for the square) are checked as numpy arrays (shape,
finite, times >= 0: what the response model asks of them) and written by orjson straight from
the arrays; only the rest of the document goes through the pydantic model. Converting the
samples to Python floats and through pydantic cost several times the plan's own output stage.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
import traceback
from functools import lru_cache
from importlib import metadata
from typing import Any

import numpy as np
import orjson
from pydantic import TypeAdapter, ValidationError

import hiika
from hiika import (
    SINGULAR_NAMES,
    DeadlinePassed,
    HiikaError,
    Robot,
    load_robot,
    robot_from_dict,
    slot_name,
    solve_ik,
)
from planner.types import PlanningError

from .errors import Problem, from_domain
from .schemas import IKResponse, PlanResult

log = logging.getLogger(__name__)

IK_RESPONSE: TypeAdapter[IKResponse] = TypeAdapter(IKResponse)
#: Everything of a plan response but the layout and the samples.
_PLAN_HEAD: TypeAdapter[Any] = TypeAdapter(PlanResult)
_SAMPLE_KEYS = ("time_from_start", "positions", "velocities", "accelerations")


@dataclasses.dataclass(frozen=True)
class JobResult:
    """What a job returns to the event loop.

    Attributes:
        body: The response JSON (empty when ``problem`` is set).
        problem: Why the job failed, or None.
        outcome: ``ok`` or a reason code, for the outcome metric.
        stage_times: Planning stage wall times [s].
        log_detail: A message for the server log only (never for the client).
    """

    body: bytes = b""
    problem: Problem | None = None
    outcome: str = "ok"
    stage_times: dict[str, float] = dataclasses.field(default_factory=dict)
    log_detail: str = ""


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


@lru_cache(maxsize=1)
def versions() -> dict[str, str]:
    """Versions of the service and of the solver libraries."""
    service = _version("hiika-planner")
    import planner

    return {
        "service": service,
        "hiika": str(getattr(hiika, "__version__", service)),
        "planner": str(getattr(planner, "__version__", service)),
        "toppra": _version("toppra"),
        "ruckig": _version("ruckig"),
    }


@lru_cache(maxsize=32)
def _preset(name: str) -> Robot:
    return load_robot(name)


def resolve_robot(spec: str | dict[str, Any]) -> Robot:
    """A preset by name (cached per process) or an inline model.

    Raises:
        UnknownRobot, InvalidRobot: from hiika.
    """
    return _preset(spec) if isinstance(spec, str) else robot_from_dict(spec)


def robot_label(spec: str | dict[str, Any]) -> str:
    """The name to echo for a robot reference."""
    return spec if isinstance(spec, str) else str(spec.get("name", "custom"))


def warm() -> int:
    """Import the planner and its solvers, load the default preset and the compiled IK kernels
    (from numba's cache, or compiled on a first start); return the pid."""
    import planner.request  # noqa: F401  (imports toppra and ruckig)

    hiika.warm_up(_preset("paper-arm"))
    versions()
    time.sleep(0.05)  # keep this process busy so that the pool spawns the next one
    return os.getpid()


def _dump(adapter: TypeAdapter[Any], payload: dict[str, Any]) -> tuple[bytes, str]:
    """Validate an output document and serialise it; on failure return the reason instead."""
    try:
        return adapter.dump_json(adapter.validate_python(payload)), ""
    except ValidationError as err:
        return b"", f"the response failed its own schema: {err}"


def _check_samples(t: np.ndarray, rows: tuple[np.ndarray, ...]) -> str:
    """What the response model asks of the samples, on the arrays; the reason if it fails.

    Times: one dimension, at least one, finite, >= 0 (``NonNegative``); positions,
    velocities, accelerations: (n, 6) (``Vec6`` rows), finite. Finite is checked already by
    :func:`planner.trajectory_document`; it is checked again here because orjson
    would write NaN as null.
    """
    if t.ndim != 1 or t.shape[0] < 1:
        return f"time_from_start has shape {t.shape}"
    if not (np.isfinite(t).all() and (t >= 0.0).all()):
        return "time_from_start has a negative or non-finite value"
    for name, x in zip(_SAMPLE_KEYS[1:], rows, strict=True):
        if x.shape != (t.shape[0], 6) or x.dtype != np.float64 or not x.flags.c_contiguous:
            return f"{name} has shape {x.shape} ({x.dtype}) for {t.shape[0]} samples"
        if not np.isfinite(x).all():
            return f"{name} has a non-finite value"
    return ""


def _check_tool_speed(speed: np.ndarray, n: int) -> str:
    """What the response model asks of ``tool_speed`` (one per sample, n of them, or none
    when not measured; finite, >= 0 [m/s]), on the array; the reason if it fails."""
    if speed.shape not in ((n,), (0,)) or speed.dtype != np.float64:
        return f"tool_speed has shape {speed.shape} ({speed.dtype}) for {n} samples"
    if not (np.isfinite(speed).all() and (speed >= 0.0).all()):
        return "tool_speed has a negative or non-finite value"
    return ""


def _dump_plan(doc: dict[str, Any], layout: str) -> tuple[bytes, str]:
    """Check a plan document against the response model and serialise it.

    ``doc`` is :func:`planner.trajectory_document` plus ``versions``: the samples are
    checked as arrays (:func:`_check_samples`, :func:`_check_tool_speed`), the rest by the
    pydantic model of the head.
    """
    if layout == "columns":
        t = doc["time_from_start"]
        rows = tuple(doc[k] for k in _SAMPLE_KEYS[1:])
        head = {k: v for k, v in doc.items() if k not in _SAMPLE_KEYS}
    else:
        points = doc["points"]
        if not points:
            return b"", "the response failed its own schema: no points"
        t = np.array([p["time_from_start"] for p in points], dtype=np.float64)
        rows = tuple(np.stack([p[k] for p in points]) for k in _SAMPLE_KEYS[1:])
        head = {k: v for k, v in doc.items() if k != "points"}
    why = _check_samples(t, rows) or _check_tool_speed(np.asarray(doc["tool_speed"]), len(t))
    if why:
        return b"", f"the response failed its own schema: {why}"
    try:
        _PLAN_HEAD.validate_python({**head, "tool_speed": []})  # checked as an array above
    except ValidationError as err:
        return b"", f"the response failed its own schema: {err}"
    body = orjson.dumps({"layout": layout, **doc}, option=orjson.OPT_SERIALIZE_NUMPY)
    return body, ""


def _internal(detail: str) -> JobResult:
    return JobResult(
        problem=Problem(500, "internal", "An internal error occurred; it has been logged.",
                        ((("server",), "internal_error", "internal error"),)),
        outcome="internal", log_detail=detail,
    )  # fmt: skip


def _expired(deadline_s: float) -> JobResult:
    msg = f"the deadline of {deadline_s:.3g} s passed before the work could finish"
    return JobResult(
        problem=Problem(504, "deadline", f"The request {msg}.",
                        ((("body", "deadline_s"), "deadline_exceeded", msg),)),
        outcome="deadline",
    )  # fmt: skip


def run_ik(
    robot: str | dict[str, Any],
    T: np.ndarray,
    method: str,
    seed: list[float] | None,
    deadline_s: float,
    submitted: float,
) -> JobResult:
    """Solve IK for a stack of poses and return the IK response document.

    Args:
        robot: Preset name or inline model (the request's ``robot``).
        T: Target tool poses in the world frame, shape (n, 4, 4) [m].
        method: ``hiika``, ``paper`` or ``analytic``.
        seed: One joint vector used as the seed of every pose, shape (6,) [rad], or None.
        deadline_s: Time budget counted from ``submitted`` [s].
        submitted: ``time.time()`` when the request was admitted.
    """
    remaining = deadline_s - (time.time() - submitted)
    if remaining <= 0:
        return _expired(deadline_s)
    try:
        return _ik(robot, T, method, seed, time.monotonic() + remaining, deadline_s)
    except Exception as err:  # never let an exception cross the process boundary
        return _internal(f"{type(err).__name__}: {err}\n{traceback.format_exc()}")


def _ik(robot: str | dict[str, Any], T: np.ndarray, method: str, seed: list[float] | None,
        deadline: float, deadline_s: float) -> JobResult:  # fmt: skip
    try:
        arm = resolve_robot(robot)
        seeds = None if seed is None else np.tile(np.asarray(seed, dtype=np.float64), (len(T), 1))
        res = solve_ik(arm, T, method=method, seed=seeds, deadline=deadline)
    except DeadlinePassed:  # checked inside the batch: the worker is free at once
        return _expired(deadline_s)
    except HiikaError as err:
        p = from_domain(err, poses_field="poses")
        if p is None:
            raise
        return JobResult(problem=p, outcome=type(err).__name__)
    results = []
    for i in range(len(T)):
        exists = res.exists[i]
        sols = []
        for slot in np.flatnonzero(exists).tolist():
            bits = int(res.singular[i, slot])
            sols.append({
                "slot": slot,
                "branch": slot_name(slot),
                "positions": res.q[i, slot].tolist(),
                "within_limits": bool(res.within_limits[i, slot]),
                "position_error": float(res.position_error[i, slot]),
                "orientation_error": float(res.orientation_error[i, slot]),
                "singular": [name for bit, name in SINGULAR_NAMES.items() if bits & bit],
            })  # fmt: skip
        reason = str(res.reason[i])
        results.append({
            "index": i,
            "n_solutions": len(sols),
            "n_within_limits": int(np.count_nonzero(exists & res.within_limits[i])),
            "solutions": sols,
            "reason": reason or ("" if sols else "no solution"),
        })  # fmt: skip
    doc = {"robot": robot_label(robot), "method": method, "results": results}
    body, why = _dump(IK_RESPONSE, doc)
    return JobResult(body=body) if body else _internal(why)


def run_plan(
    request: dict[str, Any], deadline_s: float, submitted: float, max_samples: int
) -> JobResult:
    """Plan a request document and return the plan response document.

    The deadline is enforced inside the work: ``PlanOptions.deadline`` is set from this
    process's monotonic clock to what remains of ``deadline_s`` since ``submitted``, so that a
    request abandoned by its client stops occupying the worker.

    Args:
        request: The request as validated by the route, dumped to JSON types
            (``PlanRequest.model_dump(mode="json")``): validated again here by the same model
            (:class:`planner.PlanRequest`), which is cheaper than pickling the model itself.
        deadline_s: Time budget counted from ``submitted`` [s].
        submitted: ``time.time()`` when the request was admitted.
        max_samples: Most samples a response may hold.
    """
    remaining = deadline_s - (time.time() - submitted)
    if remaining <= 0:
        return _expired(deadline_s)
    try:
        return _plan(request, remaining, max_samples)
    except Exception as err:  # never let an exception cross the process boundary
        return _internal(f"{type(err).__name__}: {err}\n{traceback.format_exc()}")


def _plan(request: dict[str, Any], remaining: float, max_samples: int) -> JobResult:
    from planner import PlanRequest, plan, plan_arguments, trajectory_document

    try:
        req = PlanRequest.model_validate(request)
        args = plan_arguments(req)
        opts = dataclasses.replace(args.options, deadline=time.monotonic() + remaining,
                                   max_samples=max_samples)  # fmt: skip
        traj = plan(args.robot, args.waypoints, options=opts, limits=args.limits,
                    start=args.start,
                    process=args.process)  # fmt: skip
    except (PlanningError, HiikaError) as err:
        p = from_domain(err, poses_field="waypoints")
        if p is None:
            raise
        return JobResult(problem=p, outcome=getattr(err, "reason", type(err).__name__))
    stage_times = {k: float(v) for k, v in traj.diagnostics.stage_times.items()}
    n = int(traj.times.shape[0])
    if n > max_samples:
        msg = (f"the trajectory has {n} samples, more than the {max_samples} a response may "
               f"hold; raise sample_period or split the path")  # fmt: skip
        return JobResult(
            problem=Problem(422, "too-many-samples", msg,
                            ((("body", "sample_period"), "too_many_samples", msg),)),
            outcome="too_many_samples", stage_times=stage_times,
        )  # fmt: skip
    m = len(req.waypoints)
    if traj.waypoint_times.shape != (m,) or traj.branches.shape != (m,):
        return _internal(f"planner returned {traj.waypoint_times.shape} waypoint times for {m}")
    for name in ("waypoint_rolls", "blend_deviations"):  # given per waypoint, or not at all
        shape = getattr(traj, name).shape
        if shape not in ((m,), (0,)):
            return _internal(f"planner returned {shape} {name} for {m} waypoints")
    doc = trajectory_document(traj, req.layout)
    doc["versions"] = versions()
    body, why = _dump_plan(doc, req.layout)
    if not body:
        return _internal(why)
    return JobResult(body=body, stage_times=stage_times)
