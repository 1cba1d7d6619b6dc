"""Work done in the pool's processes: planning and batch IK.

Everything here runs in a spawned process, takes and returns picklable values, and never lets a
domain exception cross the process boundary (their constructors take more than the message, so
they do not unpickle): failures come back as :class:`api.errors.Problem` values. Results come
back as JSON bytes already checked against the response model, so that the output check and
the serialisation cost nothing on the event loop, and one bytes object is all that crosses the
process boundary.

Request bodies arrive as the raw bytes the client sent, and are parsed and validated here, in the
worker, by the request models (the same ``json.loads`` and ``validate_python`` FastAPI would run
on the event loop, with the same error list): a 2 MB body costs the event loop nothing but its
read. Each worker runs with an address-space limit (:func:`limit_memory`); a job that runs out
of it is answered 422 and the worker goes on.

A plan's samples (about 20,000 floats for the square) are checked as numpy arrays (shape,
finite, times >= 0: what the response model asks of them) and written by orjson straight from
the arrays; only the rest of the document goes through the pydantic model. Converting the
samples to Python floats and through pydantic cost several times the plan's own output stage.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import logging
import os
import resource
import time
import traceback
from functools import lru_cache
from importlib import metadata
from typing import Any

import numpy as np
import orjson
from pydantic import BaseModel, TypeAdapter, ValidationError

import hiika
from hiika import (
    SINGULAR_NAMES,
    DeadlinePassed,
    HiikaError,
    Robot,
    forward_kinematics,
    load_robot,
    robot_from_dict,
    slot_name,
    solve_ik,
)
from planner import PlanningError, pose_matrices

from .convert import matrices_to_pose_dicts
from .errors import Problem, deadline_problem, from_domain
from .schemas import FKRequest, FKResponse, IKRequest, IKResponse, PlanRequest, PlanResult

log = logging.getLogger(__name__)

IK_RESPONSE: TypeAdapter[IKResponse] = TypeAdapter(IKResponse)
FK_RESPONSE: TypeAdapter[FKResponse] = TypeAdapter(FKResponse)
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
        invalid: The request body's validation errors, as FastAPI lists them (``loc`` under
            ``"body"``, ``type``, ``msg``; ``ctx.error`` for malformed JSON), for the route to
            raise as ``RequestValidationError``; empty when the body is valid.
        deadline_s: The deadline the request asks for, capped (:func:`check_plan`) [s].
    """

    body: bytes = b""
    problem: Problem | None = None
    outcome: str = "ok"
    stage_times: dict[str, float] = dataclasses.field(default_factory=dict)
    log_detail: str = ""
    invalid: tuple[dict[str, Any], ...] = ()
    deadline_s: float = 0.0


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


#: This process's address-space limit [MiB] (0: none), set by :func:`limit_memory`.
_memory_mb = 0


def warm(memory_mb: int = 0) -> int:
    """Set a worker process up; return its pid (the pool's initializer calls it).

    Imports the planner and its solvers, loads the default preset and the compiled IK kernels
    (from numba's cache, or compiled on a first start), then limits the address space to
    ``memory_mb`` [MiB] (0: no limit). The limit comes last so that a first start's numba
    compilation is not bounded by what a job may use.
    """
    import planner.request  # noqa: F401  (imports toppra and ruckig)

    hiika.warm_up(_preset("paper-arm"))
    versions()
    if memory_mb:
        limit_memory(memory_mb)
    return os.getpid()


def _vm_size_mb() -> float:
    """This process's mapped address space (``VmSize`` of /proc/self/status) [MiB]; 0 if unknown."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def limit_memory(memory_mb: int) -> None:
    """Limit this process's address space (``RLIMIT_AS``) to ``memory_mb`` [MiB].

    Past it, numpy's and numba's allocations raise ``MemoryError`` (answered 422 by the job
    wrappers) instead of the kernel's OOM killer ending the process, or the replica.
    """
    global _memory_mb
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = memory_mb * 1024 * 1024
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    used = _vm_size_mb()
    if used > 0.9 * memory_mb:
        log.warning("the worker maps %.0f MiB already, near its limit of %d MiB",
                    used, memory_mb)  # fmt: skip
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    _memory_mb = memory_mb


def _out_of_memory() -> JobResult:
    gc.collect()
    limit = f" ({_memory_mb} MB)" if _memory_mb else ""
    msg = f"the request needs more memory than a worker has{limit}"
    return JobResult(
        problem=Problem(422, "out-of-memory", f"The request needs more memory than a worker "
                        f"has{limit}: reduce the path, its sampling or the precision.",
                        ((("body",), "out_of_memory", msg),)),
        outcome="out_of_memory",
    )  # fmt: skip


def _validation_errors(err: ValidationError) -> tuple[dict[str, Any], ...]:
    # What FastAPI lists for a body parameter (``loc`` under "body"), without ``input`` (it
    # may be the whole body) and ``ctx`` (it may hold exceptions that do not unpickle).
    return tuple({"type": e["type"], "loc": ("body", *e["loc"]), "msg": e["msg"]}
                 for e in err.errors(include_url=False))  # fmt: skip


def _parse(model: type[BaseModel], body: bytes,
           bound: tuple[str, int]) -> tuple[Any, JobResult | None]:  # fmt: skip
    """Parse and validate a request body as FastAPI does for a body parameter of ``model``,
    then bound the length of its list field ``bound = (field, limit)`` (the server's setting).

    The same steps (``json.loads``, then ``validate_python``; an empty body is a missing
    body) and the same error items, so the problem answered is the one FastAPI's own parsing
    gave (tests/test_request_agreement.py compares it with the CLI's).

    Returns:
        The validated model and None, or None and the failure to answer.
    """
    if not body:
        missing = {"type": "missing", "loc": ("body",), "msg": "Field required"}
        return None, JobResult(invalid=(missing,), outcome="invalid")
    try:
        value = json.loads(body)
    except json.JSONDecodeError as e:
        bad = {"type": "json_invalid", "loc": ("body", e.pos), "msg": "JSON decode error",
               "ctx": {"error": e.msg}}  # fmt: skip
        return None, JobResult(invalid=(bad,), outcome="invalid")
    except ValueError:  # bytes in no JSON encoding: FastAPI's 400 (not a JSONDecodeError)
        return None, JobResult(problem=_UNREADABLE, outcome="invalid")
    try:
        req = model.model_validate(value, from_attributes=True)
    except ValidationError as err:
        return None, JobResult(invalid=_validation_errors(err), outcome="invalid")
    field, limit = bound
    n = len(getattr(req, field))
    if n > limit:
        return None, JobResult(problem=too_many(field, n, limit), outcome="invalid")
    return req, None


_UNREADABLE_MSG = "There was an error parsing the body"
#: FastAPI's answer to a body it cannot decode, as the service's HTTP error handler words it.
_UNREADABLE = Problem(400, "http", _UNREADABLE_MSG, ((("path",), "http_400", _UNREADABLE_MSG),))


def too_many(field: str, n: int, limit: int) -> Problem:
    """The 422 of a list longer than the service accepts (``loc`` ``["body", field]``)."""
    msg = f"{n} items given; at most {limit} are accepted"
    return Problem(422, "validation", f"Too many {field}: {msg}.",
                   ((("body", field), "too_long", msg),))  # fmt: skip


def _guarded(job: Any, *args: Any) -> JobResult:
    """Run a job: a ``MemoryError`` is a 422, any other exception a logged 500 (a bug)."""
    try:
        result: JobResult = job(*args)
        return result
    except MemoryError:
        return _out_of_memory()
    except Exception as err:  # never let an exception cross the process boundary
        return _internal(f"{type(err).__name__}: {err}\n{traceback.format_exc()}")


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
        key = "points" if layout == "points" else "trajectory"  # "ros": a JointTrajectory
        points = doc["points"] if key == "points" else doc[key]["points"]
        if not points:
            return b"", "the response failed its own schema: no points"
        t = np.array([p["time_from_start"] if key == "points" else
                      p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9
                      for p in points], dtype=np.float64)  # fmt: skip
        rows = tuple(np.stack([p[k] for p in points]) for k in _SAMPLE_KEYS[1:])
        head = {k: v for k, v in doc.items() if k != key}
    why = _check_samples(t, rows) or _check_tool_speed(np.asarray(doc["tool_speed"]), len(t))
    if why:
        return b"", f"the response failed its own schema: {why}"
    try:
        _PLAN_HEAD.validate_python({**head, "tool_speed": []})  # checked as an array above
    except ValidationError as err:
        return b"", f"the response failed its own schema: {err}"
    # versions with the summary, before the samples (planner.document: the summary first)
    first = {"layout": layout, "versions": doc.get("versions")}
    body = orjson.dumps({**first, **doc}, option=orjson.OPT_SERIALIZE_NUMPY)
    return body, ""


def _internal(detail: str) -> JobResult:
    return JobResult(
        problem=Problem(500, "internal", "An internal error occurred; it has been logged.",
                        ((("server",), "internal_error", "internal error"),)),
        outcome="internal", log_detail=detail,
    )  # fmt: skip


def _expired(deadline_s: float, stage: str = "queue") -> JobResult:
    """504: the deadline passed before a worker could start the request ("queue"), or inside
    the IK batch ("solve")."""
    return JobResult(problem=deadline_problem(deadline_s, stage), outcome="deadline")


def run_ik(body: bytes, max_poses: int, deadline_s: float, submitted: float) -> JobResult:
    """Parse an IK request body, solve IK for its poses and return the IK response document.

    Args:
        body: The request body as sent (``IKRequest`` JSON).
        max_poses: Most poses a request may hold.
        deadline_s: Time budget counted from ``submitted`` [s].
        submitted: ``time.time()`` when the request was admitted.
    """
    return _guarded(_run_ik, body, max_poses, deadline_s, submitted)


def _run_ik(body: bytes, max_poses: int, deadline_s: float, submitted: float) -> JobResult:
    req, failed = _parse(IKRequest, body, ("poses", max_poses))
    if failed is not None:
        return failed
    remaining = deadline_s - (time.time() - submitted)
    if remaining <= 0:
        return _expired(deadline_s)
    robot = req.robot if isinstance(req.robot, str) else req.robot.model_dump(
        mode="json", exclude_none=True)  # fmt: skip
    return _ik(robot, pose_matrices(req.poses), req.method, req.seed,
               time.monotonic() + remaining, deadline_s)


def run_fk(body: bytes, max_joint_vectors: int, deadline_s: float, submitted: float) -> JobResult:
    """Parse an FK request body and return the FK response document (tool poses).

    Args:
        body: The request body as sent (``FKRequest`` JSON).
        max_joint_vectors: Most joint vectors a request may hold.
        deadline_s: Time budget counted from ``submitted`` [s].
        submitted: ``time.time()`` when the request was admitted.
    """
    return _guarded(_run_fk, body, max_joint_vectors, deadline_s, submitted)


def _run_fk(body: bytes, max_joint_vectors: int, deadline_s: float, submitted: float
            ) -> JobResult:  # fmt: skip
    req, failed = _parse(FKRequest, body, ("positions", max_joint_vectors))
    if failed is not None:
        return failed
    if time.time() - submitted > deadline_s:
        return _expired(deadline_s)
    robot = req.robot if isinstance(req.robot, str) else req.robot.model_dump(
        mode="json", exclude_none=True)  # fmt: skip
    try:
        T = forward_kinematics(resolve_robot(robot), req.positions)
    except HiikaError as err:
        p = from_domain(err, poses_field="poses")
        if p is None:
            raise
        return JobResult(problem=p, outcome=type(err).__name__)
    doc = {"robot": robot_label(robot), "poses": matrices_to_pose_dicts(T)}
    out, why = _dump(FK_RESPONSE, doc)
    return JobResult(body=out) if out else _internal(why)


def _ik(robot: str | dict[str, Any], T: np.ndarray, method: str, seed: list[float] | None,
        deadline: float, deadline_s: float) -> JobResult:  # fmt: skip
    try:
        arm = resolve_robot(robot)
        seeds = None if seed is None else np.tile(np.asarray(seed, dtype=np.float64), (len(T), 1))
        res = solve_ik(arm, T, method=method, seed=seeds, deadline=deadline)
    except DeadlinePassed:  # checked inside the batch: the worker is free at once
        return _expired(deadline_s, "solve")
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


def check_plan(
    body: bytes, max_waypoints: int, default_deadline_s: float, max_deadline_s: float
) -> JobResult:
    """Parse and validate a plan request body; return its capped deadline, or why it fails.

    The first of a plan's two jobs: the deadline (the request's ``deadline_s``, or the
    default, capped) is only known once the body is parsed, and the pool's last-resort timeout
    of the second job (:func:`run_plan`) is that deadline plus the grace period.

    Args:
        body: The request body as sent (``PlanRequest`` JSON).
        max_waypoints: Most waypoints a request may hold.
        default_deadline_s: Deadline of a request without ``deadline_s`` [s].
        max_deadline_s: Cap applied to the request's ``deadline_s`` [s].
    """
    return _guarded(_check_plan, body, max_waypoints, default_deadline_s, max_deadline_s)


def _check_plan(
    body: bytes, max_waypoints: int, default_deadline_s: float, max_deadline_s: float
) -> JobResult:
    req, failed = _parse(PlanRequest, body, ("waypoints", max_waypoints))
    if failed is not None:
        return failed
    return JobResult(deadline_s=min(req.deadline_s or default_deadline_s, max_deadline_s))


def run_plan(
    body: bytes | dict[str, Any], deadline_s: float, submitted: float, max_samples: int
) -> JobResult:
    """Plan a request body (checked by :func:`check_plan`) and return the plan response document.

    The deadline is enforced inside the work: ``PlanOptions.deadline`` is set from this
    process's monotonic clock to what remains of ``deadline_s`` since ``submitted``, so that a
    request abandoned by its client stops occupying the worker.

    Args:
        body: The request body as sent, valid (:func:`check_plan` said so), or the same
            document parsed: validated again here by the same model
            (:class:`planner.PlanRequest`), which is cheaper than pickling the model itself.
        deadline_s: Time budget counted from ``submitted`` [s].
        submitted: ``time.time()`` when the request was admitted.
        max_samples: Most samples a response may hold.
    """
    remaining = deadline_s - (time.time() - submitted)
    if remaining <= 0:
        return _expired(deadline_s)
    return _guarded(_run_plan, body, remaining, max_samples, deadline_s)


def _run_plan(body: bytes | dict[str, Any], remaining: float, max_samples: int,
              deadline_s: float | None = None) -> JobResult:  # fmt: skip
    # A dict: a request already parsed (the tests of the job itself).
    return _plan(json.loads(body) if isinstance(body, bytes) else body, remaining, max_samples,
                 deadline_s)  # fmt: skip


def _plan(request: dict[str, Any], remaining: float, max_samples: int,
          deadline_s: float | None = None) -> JobResult:  # fmt: skip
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
        p = from_domain(err, poses_field="waypoints", deadline_s=deadline_s)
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
