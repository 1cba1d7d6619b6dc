"""Every error the service answers, as RFC 9457 ``application/problem+json``: the one place
where domain errors of :mod:`hiika` and :mod:`planner` become HTTP statuses."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from http import HTTPStatus
from typing import Any, get_args

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic_core.core_schema import ErrorType
from starlette.exceptions import HTTPException as StarletteHTTPException

from hiika import HiikaError, InvalidJoints, InvalidPose, InvalidRobot, UnknownRobot
from planner import (
    DeadlineExceeded,
    InvalidRequest,
    NonFiniteOutput,
    PlanningError,
    format_loc,
    robot_error_loc,
)

from .context import request_id_var

log = logging.getLogger(__name__)

PROBLEM_MEDIA_TYPE = "application/problem+json"
_TYPE_BASE = "https://hiika.dev/problems/"


@dataclass(frozen=True)
class Problem:
    """A problem to answer: a plain, picklable value (it crosses the process pool).

    Attributes:
        status: HTTP status.
        kind: Short slug naming the problem type (``validation``, ``unreachable``, ...).
        detail: One sentence for a person.
        errors: ``(loc, type, msg)`` per thing wrong.
        headers: Extra response headers (Allow, Retry-After, WWW-Authenticate).
    """

    status: int
    kind: str
    detail: str
    errors: tuple[tuple[tuple[str | int, ...], str, str], ...] = ()
    headers: tuple[tuple[str, str], ...] = field(default=())


#: The answer to a job whose worker process died under it (a SIGKILL, the OOM killer): the
#: pool has been replaced, so the same request may be sent again. Retry-After is added by the
#: pool.
WORKER_DIED = Problem(
    503, "worker-died",
    "The worker process running this request died before it answered; the service has "
    "restarted its workers, retry shortly.",
    ((("server",), "worker_died", "the worker process ended abruptly (killed or out of memory)"),),
)  # fmt: skip


class ProblemError(Exception):
    """Raised by routes and middleware to answer a :class:`Problem`."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        super().__init__(problem.detail)


def problem(
    status: int,
    kind: str,
    detail: str,
    errors: Sequence[tuple[Sequence[str | int], str, str]] = (),
    headers: dict[str, str] | None = None,
) -> ProblemError:
    """Build a :class:`ProblemError` to raise."""
    return ProblemError(
        Problem(
            status=status,
            kind=kind,
            detail=detail,
            errors=tuple((tuple(loc), t, m) for loc, t, m in errors),
            headers=tuple((headers or {}).items()),
        )
    )


def problem_body(p: Problem, instance: str = "") -> dict[str, Any]:
    """The JSON document of a problem (see :class:`api.schemas.Problem`)."""
    return {
        "type": "about:blank" if p.kind == "http" else _TYPE_BASE + p.kind,
        "title": HTTPStatus(p.status).phrase,
        "status": p.status,
        "detail": p.detail,
        "instance": instance,
        "request_id": request_id_var.get(),
        "errors": [{"loc": list(loc), "type": t, "msg": m} for loc, t, m in p.errors],
    }


def problem_response(p: Problem, instance: str = "") -> JSONResponse:
    """A problem as a response with the problem media type and its headers."""
    return JSONResponse(
        problem_body(p, instance),
        status_code=p.status,
        media_type=PROBLEM_MEDIA_TYPE,
        headers=dict(p.headers),
    )




#: Where a request's deadline can pass, beyond the stages of :func:`planner.plan`
#: (:data:`planner.DEADLINE_STAGES`), as the end of the sentence "The deadline of 2 s passed ...".
_DEADLINE_WHERE = {
    "queue": "before a worker could start the request",
    "worker": "before its worker answered",
    "solve": "while solving inverse kinematics",
}


def deadline_problem(deadline_s: float | None, stage: str) -> Problem:
    """504: the request's deadline passed in ``stage``.

    Args:
        deadline_s: The deadline that applied to the request [s], or None when unknown.
        stage: ``"queue"`` (the request waited for a worker past its deadline), ``"worker"``
            (the worker did not answer within the deadline and its guard time), ``"solve"``
            (inside ``/v1/ik``'s solver), or one of :data:`planner.DEADLINE_STAGES` (the
            planning stage that was running, named as ``stage 'jerk'``).
    """
    where = _DEADLINE_WHERE.get(stage, f"during planning, in stage {stage!r}")
    budget = "" if deadline_s is None else f" of {deadline_s:.3g} s"
    return Problem(
        504, "deadline", f"The request's deadline{budget} passed {where}.",
        ((("body", "deadline_s"), "deadline_exceeded", f"the deadline{budget} passed {where}"),),
    )  # fmt: skip


def from_domain(
    exc: Exception, *, poses_field: str = "poses", deadline_s: float | None = None
) -> Problem | None:
    """Map a domain error of hiika or planner to a problem; None for anything else (a bug).

    Args:
        exc: The exception raised by hiika or planner.
        poses_field: The request field whose items hiika's pose indices refer to.
        deadline_s: The request's deadline [s], named in a 504 (None: not named).

    Returns:
        The problem, with ``loc`` pointing into the request body: the error's own location
        tuple (``("waypoints", 3)``) under ``"body"``, never text parsed back.
    """
    if isinstance(exc, DeadlineExceeded):
        # The request's time ran out, whatever the stage: not a planning failure (422). The
        # item's message is the planner's own.
        p = deadline_problem(deadline_s, exc.stage)
        return replace(p, errors=tuple((loc, t, str(exc)) for loc, t, _ in p.errors))
    if isinstance(exc, PlanningError):
        if isinstance(exc, NonFiniteOutput):
            return None  # a bug of ours, not of the request
        kind = "invalid-request" if isinstance(exc, InvalidRequest) else "planning-failed"
        items = tuple((("body", *loc), t, m) for loc, t, m in exc.errors)
        return Problem(422, kind, str(exc), items)
    if isinstance(exc, UnknownRobot):
        return Problem(
            422, "unknown-robot", str(exc), ((("body", "robot"), "unknown_robot", str(exc)),)
        )
    if isinstance(exc, InvalidRobot):
        loc = ("body", *robot_error_loc(exc))
        return Problem(422, "invalid-robot", str(exc), ((loc, "invalid_robot", str(exc)),))
    if isinstance(exc, InvalidPose):
        loc = ("body", poses_field) + (() if exc.index is None else (exc.index,))
        return Problem(422, "invalid-pose", str(exc), ((loc, "invalid_pose", str(exc)),))
    if isinstance(exc, InvalidJoints):
        loc = ("body", "positions") + (() if exc.index is None else (exc.index,))
        return Problem(422, "invalid-joints", str(exc), ((loc, "invalid_joints", str(exc)),))
    if isinstance(exc, HiikaError):
        return Problem(422, "invalid-request", str(exc), ((("body",), "invalid", str(exc)),))
    return None


#: The error types of pydantic's own schema checks; any other type is a rule of the request
#: model (``quaternion_norm``, ``unknown_robot``) that a request the schema allows can break.
_SCHEMA_ERROR_TYPES = frozenset(get_args(ErrorType)) | {"json_invalid", "missing"}


def validation_detail(items: Sequence[tuple[Sequence[str | int], str, str]]) -> str:
    """The problem's sentence for validation errors: the first one, located, and how many more.

    ``"waypoints[3].orientation: quaternion norm is 0.5; it must be within 0.001 of 1 ..."``
    (the form of :class:`planner.InvalidRequest`'s message on the command line), after
    ``"The request does not match the schema: "`` when the first error is one of the schema's.
    """
    loc, etype, msg = items[0]
    path = tuple(loc)
    where = format_loc(path[1:] if path[:1] == ("body",) else path)
    more = f" (and {len(items) - 1} more)" if len(items) > 1 else ""
    head = "The request does not match the schema: " if etype in _SCHEMA_ERROR_TYPES else ""
    return f"{head}{where}: {msg}{more}"


def _validation_problem(exc: RequestValidationError) -> Problem:
    items = []
    malformed = False
    for err in exc.errors():
        loc = [p if isinstance(p, int) else str(p) for p in err.get("loc", ())]
        etype = str(err.get("type", "invalid"))
        msg = str(err.get("msg", "invalid value"))
        if etype == "json_invalid":
            malformed = True
            ctx = err.get("ctx") or {}
            msg = f"malformed JSON: {ctx.get('error', 'decode error')} at position {loc[-1]}"
            loc = ["body"]
        items.append((tuple(loc), etype, msg))
    if malformed:
        return Problem(400, "malformed-json", "The request body is not valid JSON.", tuple(items))
    return Problem(422, "validation", validation_detail(items), tuple(items))


def install_handlers(app: FastAPI) -> None:
    """Register the exception handlers that turn every error into problem+json."""

    @app.exception_handler(ProblemError)
    async def _problem(request: Request, exc: ProblemError) -> JSONResponse:
        return problem_response(exc.problem, request.url.path)

    @app.exception_handler(HiikaError)
    @app.exception_handler(PlanningError)
    async def _domain(request: Request, exc: Exception) -> JSONResponse:
        p = from_domain(exc, poses_field="positions" if isinstance(exc, InvalidJoints) else "poses")
        if p is None:
            raise exc
        return problem_response(p, request.url.path)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return problem_response(_validation_problem(exc), request.url.path)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        status = exc.status_code
        detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(status).phrase
        if status == 404 and detail == "Not Found":
            detail = f"No resource at {request.url.path}."
        if status == 405 and detail == "Method Not Allowed":
            detail = f"{request.method} is not allowed here."
        # Pass the headers through: a 405 must carry Allow (RFC 9110, 15.5.6).
        p = Problem(status, "http", detail, ((("path",), "http_" + str(status), detail),),
                    tuple((exc.headers or {}).items()))  # fmt: skip
        return problem_response(p, request.url.path)

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception) -> JSONResponse:
        # A bug: log it with the request id, answer without internals.
        log.exception("unhandled error", extra={"path": request.url.path})
        p = Problem(500, "internal", "An internal error occurred; it has been logged.",
                    ((("server",), "internal_error", "internal error"),))  # fmt: skip
        return problem_response(p, request.url.path)
