"""The ``/v1`` endpoints (robots, FK, IK, plan) and the operational ones (health, metrics).

``POST /v1/fk``, ``/v1/ik`` and ``/v1/plan`` take an admission slot of the worker pool before
their body is parsed (a full service answers 503 at once, whatever the body), then hand the raw
body to a worker process, which parses and validates it with the request model and does the
work: no JSON parsing or validation runs on the event loop. Each is served by a route that
declares no body parameter (so FastAPI reads and parses nothing), registered before a
documentation-only route of the same path and method that declares the body model, so that the
OpenAPI document describes the request bodies exactly as FastAPI generates them (same schemas,
same component names, same examples). Starlette serves the first route that matches.
"""

from __future__ import annotations

import json
import secrets
import time
from typing import Annotated, Any

from fastapi import APIRouter, Body, Depends, Path, Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from hiika import Robot, load_robot, robot_names
from planner.robot_model import preset_model

from . import worker
from .errors import ProblemError, problem
from .examples import FK_EXAMPLES, IK_EXAMPLES, examples, plan_examples
from .pool import WorkerPool
from .schemas import (
    ExampleInfo,
    ExampleList,
    FKRequest,
    FKResponse,
    Health,
    IKRequest,
    IKResponse,
    PlanRequest,
    PlanResponse,
    Problem,
    Readiness,
    RobotInfo,
    RobotList,
)
from .settings import Settings

JSON = "application/json"

_RETRY_AFTER = {"Retry-After": {"description": "Seconds to wait before retrying.",
                                 "schema": {"type": "integer", "minimum": 0}}}
#: Error responses of the /v1 operations that take a JSON body (documented as problems).
_BODY: dict[int | str, dict[str, Any]] = {
    400: {"model": Problem, "description": "Malformed JSON."},
    408: {"model": Problem, "description": "The body did not arrive within HIIKA_BODY_TIMEOUT_S."},
    413: {"model": Problem, "description": "Body larger than the configured limit."},
    415: {"model": Problem, "description": "Body is not application/json."},
    422: {"model": Problem, "description": "Invalid request, or the work failed on it."},
}
_POOLED: dict[int | str, dict[str, Any]] = {
    **_BODY,
    503: {"model": Problem, "description": "Saturated or starting; see Retry-After.",
          "headers": _RETRY_AFTER},
    504: {"model": Problem, "description": "The request's deadline passed."},
}
#: Added to every /v1 operation when a token is configured (api.app.create_app).
UNAUTHORIZED: dict[int | str, dict[str, Any]] = {
    401: {"model": Problem, "description": "Missing or wrong bearer token.",
          "headers": {"WWW-Authenticate": {"description": "`Bearer realm=\"hiika\"`.",
                                           "schema": {"type": "string"}}}},
}


def _settings(request: Request) -> Settings:
    return request.app.state.settings


def _pool(request: Request) -> WorkerPool:
    pool: WorkerPool | None = getattr(request.app.state, "pool", None)
    if pool is None:  # the lifespan has not run (an app served without it)
        raise problem(503, "unavailable", "The service is starting or shutting down.",
                      [(("server",), "unavailable", "no worker pool")], {"Retry-After": "1"})
    return pool


_bearer = HTTPBearer(auto_error=False, description="Required when HIIKA_AUTH_TOKEN is set.")


def require_token(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """Check the bearer token when the service has one configured.

    Raises:
        ProblemError: 401 with ``WWW-Authenticate: Bearer``.
    """
    token = _settings(request).auth_token
    if token is None:
        return
    given = credentials.credentials if credentials is not None else ""
    if not secrets.compare_digest(given.encode(), token.get_secret_value().encode()):
        raise problem(
            401, "unauthorized", "A valid bearer token is required.",
            [(("header", "authorization"), "unauthorized", "missing or wrong bearer token")],
            {"WWW-Authenticate": 'Bearer realm="hiika"'},
        )  # fmt: skip


#: The app includes it with ``require_token`` when a token is configured (so that the schema
#: declares the bearer scheme only when it is enforced).
v1 = APIRouter(prefix="/v1")
ops = APIRouter(tags=["operations"])


def _default_deadline(settings: Settings) -> float:
    return min(settings.default_deadline_s, settings.max_deadline_s)


def _failed(request: Request, result: worker.JobResult) -> None:
    """Raise what a job answered instead of a document: a validation error, a problem."""
    if result.log_detail:
        request.app.state.log.error("job failed: %s", result.log_detail)
    if result.invalid:
        raise RequestValidationError(list(result.invalid))
    if result.problem is not None:
        raise ProblemError(result.problem)


def _answer(request: Request, result: worker.JobResult) -> Response:
    _failed(request, result)
    return Response(result.body, media_type=JSON)


def _served_first(name: str) -> Exception:
    # The documentation-only routes below are never reached: the route of the same path and
    # method registered before them serves every request.
    return RuntimeError(f"{name} is documentation only; its path is served by an earlier route")


PresetName = Annotated[str, Path(description="A robot preset's name, as GET /v1/robots lists "
                                               "them, e.g. paper-arm.")]  # fmt: skip
ExampleName = Annotated[str, Path(description="An example's name, as GET /v1/examples lists "
                                               "them, e.g. square.")]  # fmt: skip


@v1.get("/robots", response_model=RobotList, tags=["robots"], operation_id="list_robots",
        summary="List the robot presets")
def list_robots(request: Request) -> Any:
    """The robot presets with their DH tables, fixed frames and limits."""
    return request.app.state.robots


@v1.get(
    "/robots/{name}", response_model=RobotInfo, tags=["robots"], operation_id="get_robot",
    summary="Get one robot preset",
    responses={404: {"model": Problem, "description": "No preset of that name."}},
)  # fmt: skip
def get_robot(name: PresetName, request: Request) -> Any:
    """One robot preset."""
    for info in request.app.state.robots.robots:
        if info.name == name:
            return info
    known = ", ".join(r.name for r in request.app.state.robots.robots)
    raise problem(404, "unknown-robot", f"No robot preset {name!r}; known: {known}.",
                  [(("path", "name"), "unknown_robot", f"known presets: {known}")])  # fmt: skip


@v1.get("/examples", response_model=ExampleList, tags=["examples"], operation_id="list_examples",
        summary="List the example plan requests")
def list_examples() -> Any:
    """The example plan requests shipped with the service (the paper's square, ...)."""
    return ExampleList(examples=[
        ExampleInfo(name=name, summary=entry["summary"],
                    waypoints=len(entry["request"].get("waypoints", [])))
        for name, entry in examples().items()
    ])  # fmt: skip


@v1.get(
    "/examples/{name}", response_model=PlanRequest, tags=["examples"], operation_id="get_example",
    summary="Get one example plan request",
    responses={404: {"model": Problem, "description": "No example of that name."}},
)  # fmt: skip
def get_example(name: ExampleName) -> Any:
    """One example plan request, as it is sent to ``POST /v1/plan``."""
    entry = examples().get(name)
    if entry is None:
        known = ", ".join(examples()) or "none"
        msg = f"known examples: {known}"
        raise problem(404, "unknown-example", f"No example {name!r}; known: {known}.",
                      [(("path", "name"), "unknown_example", msg)])  # fmt: skip
    return Response(json.dumps(entry["request"]), media_type=JSON)


async def _kinematics(request: Request, job: Any, limit: int) -> Response:
    settings, pool = _settings(request), _pool(request)
    deadline_s = _default_deadline(settings)
    async with pool.slot():
        submitted = time.time()
        body = await request.body()
        result: worker.JobResult = await pool.run(
            job, body, limit, deadline_s, submitted,
            timeout=deadline_s + settings.deadline_grace_s,
        )  # fmt: skip
    return _answer(request, result)


@v1.post("/fk", include_in_schema=False)
async def serve_fk(request: Request) -> Response:
    """``POST /v1/fk`` (documented by :func:`fk`): admitted, then parsed and run in the pool."""
    return await _kinematics(request, worker.run_fk, _settings(request).max_joint_vectors)


@v1.post("/ik", include_in_schema=False)
async def serve_ik(request: Request) -> Response:
    """``POST /v1/ik`` (documented by :func:`ik`): admitted, then parsed and run in the pool."""
    return await _kinematics(request, worker.run_ik, _settings(request).max_poses)


@v1.post("/plan", include_in_schema=False)
async def serve_plan(request: Request) -> Response:
    """``POST /v1/plan`` (documented by :func:`plan`): admitted, then parsed and planned.

    Two jobs: the first parses and validates the body and returns the request's deadline
    (known only once parsed), the second plans, with the pool's last-resort timeout at that
    deadline plus the grace period, both counted from admission.
    """
    settings, pool = _settings(request), _pool(request)
    grace = settings.deadline_grace_s
    async with pool.slot():
        submitted = time.time()
        body = await request.body()
        checked: worker.JobResult = await pool.run(
            worker.check_plan, body, settings.max_waypoints, settings.default_deadline_s,
            settings.max_deadline_s, timeout=settings.max_deadline_s + grace,
        )  # fmt: skip
        _failed(request, checked)
        deadline_s = checked.deadline_s
        remaining = max(0.0, deadline_s - (time.time() - submitted))
        result: worker.JobResult = await pool.run(
            worker.run_plan, body, deadline_s, submitted, settings.max_samples,
            timeout=remaining + grace,
        )  # fmt: skip
    metrics = request.app.state.metrics
    metrics.plan_outcomes.labels(result.outcome).inc()
    for stage, seconds in result.stage_times.items():
        metrics.stage_seconds.labels(stage).observe(seconds)
    return _answer(request, result)


@v1.post("/fk", response_model=FKResponse, tags=["kinematics"], responses=_POOLED,
         operation_id="forward_kinematics", summary="Forward kinematics of joint vectors")
def fk(req: Annotated[FKRequest, Body(openapi_examples=FK_EXAMPLES)]) -> Any:
    """Tool poses (world frame) of joint vectors [rad], in request order."""
    raise _served_first("fk")


@v1.post("/ik", response_model=IKResponse, tags=["kinematics"], responses=_POOLED,
         operation_id="inverse_kinematics", summary="Every inverse kinematics solution of poses")
def ik(req: Annotated[IKRequest, Body(openapi_examples=IK_EXAMPLES)]) -> Any:
    """Every IK solution of each pose, with its checks; a reason where there is none.

    Each solution keeps its branch slot (0..7: elbow, shoulder and flip bits), so the same slot
    means the same arm configuration from pose to pose.
    """
    raise _served_first("ik")


@v1.post("/plan", response_model=PlanResponse, tags=["planning"], responses=_POOLED,
         operation_id="plan", summary="Plan a Cartesian path into a joint trajectory")
def plan(req: Annotated[PlanRequest, Body(openapi_examples=plan_examples())]) -> Any:
    """Plan a Cartesian path into a time-parameterised, jerk-limited joint trajectory.

    Failures name the waypoint and the reason (``loc`` like ``["body", "waypoints", 3]``); a
    success always covers the whole path.
    """
    raise _served_first("plan")


@ops.get("/healthz", response_model=Health, operation_id="healthz", summary="Liveness probe")
async def healthz() -> Any:
    """Alive: the event loop answers."""
    return Health(status="ok")


@ops.get(
    "/readyz", response_model=Readiness, operation_id="readyz", summary="Readiness probe",
    responses={503: {"model": Problem, "description": "Starting or draining.",
                     "headers": _RETRY_AFTER}},
)  # fmt: skip
async def readyz(request: Request) -> Any:
    """Ready: every worker is warm and the service is not draining."""
    pool = _pool(request)
    pool.check()
    warm, alive = len(pool.warm_pids), len(pool.alive_pids)
    state = "ready" if pool.ready else ("draining" if pool.draining else "starting")
    if state != "ready":
        msg = f"{warm}/{pool.workers} workers warm, {alive} alive"
        raise problem(503, "not-ready", f"The service is {state}.",
                      [(("server",), state, msg)], {"Retry-After": "1"})  # fmt: skip
    return Readiness(status="ready", workers=pool.workers, workers_warm=warm,
                     workers_alive=alive, in_flight=pool.in_flight,
                     capacity=pool.capacity)  # fmt: skip


@ops.get(
    "/metrics",
    response_class=Response, operation_id="metrics", summary="Prometheus metrics",
    responses={200: {"content": {CONTENT_TYPE_LATEST.split(";")[0]: {"schema": {"type": "string"}}},
                     "description": "Prometheus text format."}},
)  # fmt: skip
async def metrics(request: Request) -> Response:
    """Prometheus metrics: requests, latencies, planning stage times, plan outcomes."""
    return Response(generate_latest(request.app.state.metrics.registry),
                    media_type=CONTENT_TYPE_LATEST)  # fmt: skip


def preset_list() -> RobotList:
    """Every preset as :class:`RobotInfo`, validated once at start-up."""
    return RobotList.model_validate(
        {"robots": [_no_negative_zero(_preset_info(load_robot(name))) for name in robot_names()]}
    )


def _preset_info(robot: Robot) -> dict[str, Any]:
    model = preset_model(robot)
    return {**robot.to_dict(), "model": None if model is None else model.model_dump()}


def _no_negative_zero(value: Any) -> Any:
    """``value`` with every float ``-0.0`` written as ``0.0`` (as the plan documents do)."""
    if isinstance(value, float):
        return value + 0.0  # -0.0 + 0.0 is +0.0
    if isinstance(value, dict):
        return {k: _no_negative_zero(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_no_negative_zero(v) for v in value]
    return value
