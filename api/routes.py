"""The ``/v1`` endpoints (robots, FK, IK, plan) and the operational ones (health, metrics)."""

from __future__ import annotations

import json
import secrets
import time
from typing import Annotated, Any

from fastapi import APIRouter, Body, Depends, Request, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from hiika import forward_kinematics, load_robot, robot_names
from planner import pose_matrices

from . import worker
from .convert import matrices_to_pose_dicts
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

#: Error responses every /v1 operation may give (documented with the problem media type).
_COMMON: dict[int | str, dict[str, Any]] = {
    400: {"model": Problem, "description": "Malformed JSON."},
    401: {"model": Problem, "description": "Missing or wrong bearer token (when one is set)."},
    413: {"model": Problem, "description": "Body larger than the configured limit."},
    415: {"model": Problem, "description": "Body is not application/json."},
    422: {"model": Problem, "description": "Invalid request, or the work failed on it."},
}
_POOLED: dict[int | str, dict[str, Any]] = {
    **_COMMON,
    503: {"model": Problem, "description": "Saturated or starting; see Retry-After."},
    504: {"model": Problem, "description": "The request's deadline passed."},
}


def _settings(request: Request) -> Settings:
    return request.app.state.settings


def _pool(request: Request) -> WorkerPool:
    return request.app.state.pool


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
v1 = APIRouter(prefix="/v1", responses=_COMMON)
ops = APIRouter(tags=["operations"])


def _too_many(field: str, n: int, limit: int) -> Exception:
    msg = f"{n} items given; at most {limit} are accepted"
    return problem(422, "validation", f"Too many {field}: {msg}.",
                   [(("body", field), "too_long", msg)])  # fmt: skip


def _robot_spec(robot: Any) -> str | dict[str, Any]:
    return robot if isinstance(robot, str) else robot.model_dump(mode="json", exclude_none=True)


def _deadline(settings: Settings, requested: float | None) -> float:
    return min(requested or settings.default_deadline_s, settings.max_deadline_s)


def _answer(request: Request, result: worker.JobResult) -> Response:
    if result.log_detail:
        request.app.state.log.error("job failed: %s", result.log_detail)
    if result.problem is not None:
        raise ProblemError(result.problem)
    return Response(result.body, media_type=JSON)


@v1.get("/robots", response_model=RobotList, tags=["robots"])
def list_robots(request: Request) -> Any:
    """The robot presets with their DH tables, fixed frames and limits."""
    return request.app.state.robots


@v1.get(
    "/robots/{name}", response_model=RobotInfo, tags=["robots"],
    responses={404: {"model": Problem, "description": "No preset of that name."}},
)  # fmt: skip
def get_robot(name: str, request: Request) -> Any:
    """One robot preset."""
    for info in request.app.state.robots.robots:
        if info.name == name:
            return info
    known = ", ".join(r.name for r in request.app.state.robots.robots)
    raise problem(404, "unknown-robot", f"No robot preset {name!r}; known: {known}.",
                  [(("path", "name"), "unknown_robot", f"known presets: {known}")])  # fmt: skip


@v1.get("/examples", response_model=ExampleList, tags=["examples"])
def list_examples() -> Any:
    """The example plan requests shipped with the service (the paper's square, ...)."""
    return ExampleList(examples=[
        ExampleInfo(name=name, summary=entry["summary"],
                    waypoints=len(entry["request"].get("waypoints", [])))
        for name, entry in examples().items()
    ])  # fmt: skip


@v1.get(
    "/examples/{name}", response_model=PlanRequest, tags=["examples"],
    responses={404: {"model": Problem, "description": "No example of that name."}},
)  # fmt: skip
def get_example(name: str) -> Any:
    """One example plan request, as it is sent to ``POST /v1/plan``."""
    entry = examples().get(name)
    if entry is None:
        known = ", ".join(examples()) or "none"
        msg = f"known examples: {known}"
        raise problem(404, "unknown-example", f"No example {name!r}; known: {known}.",
                      [(("path", "name"), "unknown_example", msg)])  # fmt: skip
    return Response(json.dumps(entry["request"]), media_type=JSON)


@v1.post("/fk", response_model=FKResponse, tags=["kinematics"])
def fk(request: Request, req: Annotated[FKRequest, Body(openapi_examples=FK_EXAMPLES)]) -> Any:
    """Tool poses (world frame) of joint vectors [rad], in request order."""
    settings = _settings(request)
    if len(req.positions) > settings.max_joint_vectors:
        raise _too_many("positions", len(req.positions), settings.max_joint_vectors)
    arm = worker.resolve_robot(_robot_spec(req.robot))
    T = forward_kinematics(arm, req.positions)
    out = FKResponse.model_validate(
        {"robot": worker.robot_label(_robot_spec(req.robot)), "poses": matrices_to_pose_dicts(T)}
    )
    return Response(out.model_dump_json(), media_type=JSON)


@v1.post("/ik", response_model=IKResponse, tags=["kinematics"], responses=_POOLED)
async def ik(
    request: Request, req: Annotated[IKRequest, Body(openapi_examples=IK_EXAMPLES)]
) -> Any:
    """Every IK solution of each pose, with its checks; a reason where there is none.

    Each solution keeps its branch slot (0..7: elbow, shoulder and flip bits), so the same slot
    means the same arm configuration from pose to pose.
    """
    settings = _settings(request)
    if len(req.poses) > settings.max_poses:
        raise _too_many("poses", len(req.poses), settings.max_poses)
    deadline_s = _deadline(settings, None)
    result = await _pool(request).run(
        worker.run_ik, _robot_spec(req.robot), pose_matrices(req.poses), req.method,
        req.seed, deadline_s, time.time(), timeout=deadline_s + 1.0,
    )  # fmt: skip
    return _answer(request, result)


@v1.post("/plan", response_model=PlanResponse, tags=["planning"], responses=_POOLED)
async def plan(
    request: Request, req: Annotated[PlanRequest, Body(openapi_examples=plan_examples())]
) -> Any:
    """Plan a Cartesian path into a time-parameterised, jerk-limited joint trajectory.

    Failures name the waypoint and the reason (``loc`` like ``["body", "waypoints", 3]``); a
    success always covers the whole path.
    """
    settings = _settings(request)
    if len(req.waypoints) > settings.max_waypoints:
        raise _too_many("waypoints", len(req.waypoints), settings.max_waypoints)
    deadline_s = _deadline(settings, req.deadline_s)
    # The validated request crosses to the worker as JSON types (pickled cheaply) and is
    # validated there again by the same model: no second parser.
    doc = req.model_dump(mode="json", exclude_none=True)
    result: worker.JobResult = await _pool(request).run(
        worker.run_plan, doc, deadline_s, time.time(), settings.max_samples,
        timeout=deadline_s + 2.0,
    )  # fmt: skip
    metrics = request.app.state.metrics
    metrics.plan_outcomes.labels(result.outcome).inc()
    for stage, seconds in result.stage_times.items():
        metrics.stage_seconds.labels(stage).observe(seconds)
    return _answer(request, result)


@ops.get("/healthz", response_model=Health)
async def healthz() -> Any:
    """Alive: the event loop answers."""
    return Health(status="ok")


@ops.get(
    "/readyz", response_model=Readiness,
    responses={503: {"model": Problem, "description": "Starting or draining."}},
)  # fmt: skip
async def readyz(request: Request) -> Any:
    """Ready: every worker is warm and the service is not draining."""
    pool = _pool(request)
    pool.check()
    state = "ready" if pool.ready else ("draining" if pool.draining else "starting")
    if state != "ready":
        raise problem(503, "not-ready", f"The service is {state}.",
                      [(("server",), state, f"{len(pool.warm_pids)}/{pool.workers} workers warm")],
                      {"Retry-After": "1"})  # fmt: skip
    return Readiness(status="ready", workers=pool.workers, workers_warm=len(pool.warm_pids),
                     in_flight=pool.in_flight, capacity=pool.capacity)  # fmt: skip


@ops.get(
    "/metrics",
    response_class=Response,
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
        {"robots": [load_robot(name).to_dict() for name in robot_names()]}
    )
