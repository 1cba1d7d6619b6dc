"""The application factory: routes, error handlers, middleware, docs, the worker pool."""

from __future__ import annotations

import json
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import Depends, FastAPI
from fastapi.openapi.utils import get_openapi
from starlette.staticfiles import StaticFiles

from . import worker
from .docs import install_docs
from .errors import PROBLEM_MEDIA_TYPE, install_handlers
from .metrics import Metrics
from .middleware import ProblemCORSMiddleware, RequestGuard
from .pool import PRIME_KERNELS, WorkerPool
from .routes import UNAUTHORIZED, ops, preset_list, require_token, v1
from .settings import Settings, get_settings
from .web import STATIC_DIR, install_web

log = logging.getLogger("api")

DESCRIPTION = """\
Exact, complete inverse kinematics (HIIKA) and jerk-limited Cartesian trajectory planning for
6-DOF arms with reduced wrists. SI units throughout (m, rad, s). Poses are
`{"position": {"x", "y", "z"}, "orientation": {"w", "x", "y", "z"}}` in the world frame; a
quaternion whose norm is off by more than 1e-3 is rejected. Every error is
`application/problem+json` (RFC 9457) with an `errors` list of `{loc, type, msg}`.

Any request can also be answered, before it reaches an operation: 431 (request head over
16 KiB), 408 (head or body too slow), 413 (a body, on any method, over the size limit) and 405
with an `Allow` header naming the methods of that path (a method the path does not have; not
listed under the operations, which OpenAPI describes by method). A 415 carries
`Accept-Post: application/json`.
"""


#: What the server's edge may answer to any request, before routing (api.server,
#: api.middleware): declared on every operation.
_EDGE = {
    "408": "The request head or body did not arrive in time (HIIKA_HEADER_TIMEOUT_S, "
           "HIIKA_BODY_TIMEOUT_S).",
    "413": "Body larger than the configured limit (HIIKA_MAX_BODY_BYTES), on any method.",
    "431": "Request head larger than 16 KiB.",
}  # fmt: skip

_REQUEST_ID = {"X-Request-ID": {
    "description": "The request's id: the client's X-Request-ID when it sent one, else a new one.",
    "schema": {"type": "string"},
}}  # fmt: skip


def _problem_openapi(app: FastAPI) -> dict[str, Any]:
    """The OpenAPI schema, with every 4xx/5xx response under the problem media type.

    Also: FastAPI's automatic 422 is dropped from operations without a body (a string path
    parameter cannot fail validation), and with it FastAPI's validation error components,
    which nothing returns (:func:`_drop_unreferenced`); every response declares
    ``X-Request-ID``.
    """
    if app.openapi_schema is None:
        schema = get_openapi(
            title=app.title, version=app.version, description=app.description, routes=app.routes
        )
        for path_item in schema.get("paths", {}).values():
            for op in path_item.values():
                if "requestBody" not in op:
                    op.get("responses", {}).pop("422", None)
                responses = op.setdefault("responses", {})
                for code, text in _EDGE.items():
                    responses.setdefault(code, {"description": text, "content": {
                        "application/json": {"schema": {"$ref": "#/components/schemas/Problem"}}
                    }})  # fmt: skip
                if "415" in responses:
                    responses["415"]["headers"] = {"Accept-Post": {
                        "description": "`application/json`.", "schema": {"type": "string"}}}
                for code, resp in responses.items():
                    resp["headers"] = {**resp.get("headers", {}), **_REQUEST_ID}
                    content = resp.get("content", {})
                    if code[0] in "45" and "application/json" in content:
                        resp["content"] = {PROBLEM_MEDIA_TYPE: content["application/json"]}
        _drop_unreferenced(schema, FASTAPI_VALIDATION_SCHEMAS)
        _server_limits(schema, app.state.settings)
        for component in schema.get("components", {}).get("schemas", {}).values():
            _d_last(component)
        app.openapi_schema = schema
    return app.openapi_schema


#: The list fields whose length this server's settings bound: (component, property, setting).
_LIST_LIMITS = (("PlanRequest", "waypoints", "max_waypoints"), ("IKRequest", "poses", "max_poses"),
                ("FKRequest", "positions", "max_joint_vectors"))  # fmt: skip


def _server_limits(schema: dict[str, Any], settings: Settings) -> None:
    """Write this server's list bounds (``HIIKA_MAX_WAYPOINTS``, ...) into the document as
    ``maxItems``, so that it accepts no longer list than the server does."""
    components = schema.get("components", {}).get("schemas", {})
    for component, prop, setting in _LIST_LIMITS:
        field = components.get(component, {}).get("properties", {}).get(prop)
        if field is None:
            continue
        limit = int(getattr(settings, setting))
        field["maxItems"] = limit
        env = "HIIKA_" + setting.upper()
        field["description"] = f"{field.get('description', '')} At most {limit} ({env})."


#: FastAPI's own components of its automatic 422 response: never returned here (a validation
#: error is an ``application/problem+json`` :class:`api.schemas.Problem`).
FASTAPI_VALIDATION_SCHEMAS = ("HTTPValidationError", "ValidationError")


def _refs(node: Any) -> set[str]:
    """The component names ``node`` refers to (``#/components/schemas/NAME``)."""
    if isinstance(node, dict):
        ref = node.get("$ref")
        own = {ref.rsplit("/", 1)[-1]} if isinstance(ref, str) else set()
        return own.union(*(_refs(v) for v in node.values()))
    if isinstance(node, list):
        return set().union(*(_refs(v) for v in node))
    return set()


def _drop_unreferenced(schema: dict[str, Any], names: tuple[str, ...]) -> None:
    """Remove the components ``names`` that nothing else in the document refers to."""
    components = schema.get("components", {}).get("schemas", {})
    removed = True
    while removed:
        removed = False
        for name in names:
            if name not in components:
                continue
            rest = {k: v for k, v in schema.items() if k != "components"}
            others = {k: v for k, v in components.items() if k != name}
            if name not in _refs(rest) | _refs(others):
                del components[name]
                removed = True


def _d_last(component: dict[str, Any]) -> None:
    """Keep a property named ``d`` (a DH offset) from breaking openapi-python-client's models.

    The generator binds each property to a local of its name in ``from_dict``, reading them
    (required first, then optional, in document order) from a dict that is also called ``d``.
    A ``d`` read last shadows nothing: it is moved to the end of its object's properties. When
    an optional property must follow a required ``d`` (the DH table's ``theta_offset``), the
    object is documented as a closed map of its columns instead, which validates the same
    documents (``propertyNames``, ``required``, ``patternProperties`` per column) and whose
    values the generator parses without locals of their names.
    tests/api/test_generated_client.py keeps the generated client working.
    """
    props: dict[str, Any] = component.get("properties", {})
    if "d" not in props:
        return
    required = set(component.get("required", []))
    if "d" not in required or set(props) <= required:
        component["properties"] = {**{k: v for k, v in props.items() if k != "d"}, "d": props["d"]}
        return
    component.pop("properties")
    lines = [f"`{name}`: {prop.get('description', '').rstrip('.')}"
             for name, prop in props.items()]  # fmt: skip
    defaults = [f"`{name}` defaults to {json.dumps(prop['default'])}"
                for name, prop in props.items() if "default" in prop]  # fmt: skip
    component["propertyNames"] = {"enum": list(props)}
    component["patternProperties"] = {f"^{name}$": prop for name, prop in props.items()}
    kinds = [v for i, v in enumerate(props.values()) if v not in list(props.values())[:i]]
    component["additionalProperties"] = kinds[0] if len(kinds) == 1 else {"anyOf": kinds}
    component["description"] = " ".join(
        [component.get("description", ""), "Keys:", "; ".join(lines) + ".",
         *(d + "." for d in defaults)]
    )


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the service.

    Args:
        settings: Configuration; None reads it from the ``HIIKA_*`` environment.
    """
    settings = settings or get_settings()
    metrics = Metrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        pool = WorkerPool(settings.workers, settings.queue_limit, settings.retry_after_s, metrics,
                          memory_mb=settings.worker_memory_mb)  # fmt: skip
        app.state.pool = pool
        await pool.start(worker.warm, prime=PRIME_KERNELS)
        log.info("started", extra={"workers": settings.workers, "capacity": pool.capacity})
        try:
            yield
        finally:
            await pool.stop()
            log.info("stopped")

    app = FastAPI(
        title="HIIKA planner",
        version=worker.versions()["service"],
        description=DESCRIPTION,
        docs_url=None,
        redoc_url=None,
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.metrics = metrics
    app.state.log = log
    app.state.robots = preset_list()
    install_handlers(app)
    # require_token depends on an HTTPBearer scheme: with it, the document declares the scheme
    # (components.securitySchemes) and the security of every /v1 operation.
    if settings.auth_token is not None:
        app.include_router(v1, dependencies=[Depends(require_token)], responses=UNAUTHORIZED)
    else:
        app.include_router(v1)
    app.include_router(ops)
    install_docs(app)
    # The web page: api/static/index.html at "/", its script and styles at /static.
    install_web(app)
    app.mount("/static", StaticFiles(directory=STATIC_DIR, check_dir=False), name="static")

    app.openapi = lambda: _problem_openapi(app)  # type: ignore[method-assign]
    if settings.cors_origins:
        app.add_middleware(
            ProblemCORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST"],
            allow_headers=["Authorization", "Content-Type", "X-Request-ID"],
            expose_headers=["X-Request-ID", "Retry-After"],
        )
    json_paths = {"/v1/fk", "/v1/ik", "/v1/plan"}
    app.add_middleware(
        RequestGuard, metrics=metrics, max_body_bytes=settings.max_body_bytes,
        json_paths=json_paths, body_timeout_s=settings.body_timeout_s,
    )  # fmt: skip
    return app
