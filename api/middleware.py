"""The outermost ASGI layer: request id, access log, HTTP metrics, body size and media type.

It is plain ASGI (not ``BaseHTTPMiddleware``) so that it can refuse a body before it is read and
answer 413/415 as problem+json: Starlette's own body limit answers text/plain, outside the
exception handlers (see the service notes).
"""

from __future__ import annotations

import logging
import re
import time
import uuid
from collections.abc import Collection
from email.message import Message

from starlette.types import ASGIApp, Receive, Scope, Send
from starlette.types import Message as AsgiMessage

from .context import request_id_var
from .errors import Problem, problem_response
from .metrics import Metrics

log = logging.getLogger("api.access")

_SAFE_ID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")
_BODY_METHODS = frozenset({"POST", "PUT", "PATCH"})
INTERNAL = Problem(
    500, "internal", "An internal error occurred; it has been logged.",
    ((("server",), "internal_error", "internal error"),),
)  # fmt: skip


def _is_json(content_type: str) -> bool:
    msg = Message()
    msg["content-type"] = content_type
    sub = msg.get_content_subtype()
    return msg.get_content_maintype() == "application" and (sub == "json" or sub.endswith("+json"))


class RequestGuard:
    """Tags, measures and bounds every HTTP request.

    Args:
        app: The wrapped application.
        metrics: Where request counts and durations go.
        max_body_bytes: Larger bodies are answered 413 without being read further.
        json_paths: Paths whose POST bodies must be ``application/json`` (else 415).
    """

    def __init__(
        self, app: ASGIApp, *, metrics: Metrics, max_body_bytes: int, json_paths: Collection[str]
    ) -> None:
        """Wrap ``app``."""
        self.app, self.metrics = app, metrics
        self.max_body_bytes, self.json_paths = max_body_bytes, frozenset(json_paths)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Serve one ASGI connection scope."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        given = headers.get("x-request-id", "")
        rid = given if _SAFE_ID.match(given) else uuid.uuid4().hex
        token = request_id_var.set(rid)
        start = time.perf_counter()
        status = 500
        method, path = scope["method"], scope["path"]

        started = False

        async def send_tagged(message: AsgiMessage) -> None:
            nonlocal status, started
            if message["type"] == "http.response.start":
                status, started = message["status"], True
                message.setdefault("headers", [])
                message["headers"] = [*message["headers"], (b"x-request-id", rid.encode())]
            await send(message)

        try:
            refusal, receive = await self._check_body(method, path, headers, receive)
            if refusal is not None:
                await problem_response(refusal, path)(scope, receive, send_tagged)
            else:
                await self.app(scope, receive, send_tagged)
        except Exception:
            # A bug. Answer here, inside the request's context, so that the problem carries the
            # request id (Starlette's outermost error middleware runs after it is gone).
            if started:
                raise
            log.exception("unhandled error", extra={"path": path})
            await problem_response(INTERNAL, path)(scope, receive, send_tagged)
        finally:
            elapsed = time.perf_counter() - start
            route = getattr(scope.get("route"), "path", None) or "unmatched"
            self.metrics.requests.labels(method, route, str(status)).inc()
            self.metrics.latency.labels(method, route).observe(elapsed)
            log.info(
                "%s %s %d %.1f ms", method, path, status, elapsed * 1e3,
                extra={"method": method, "path": path, "status": status, "request_id": rid,
                       "duration_ms": round(elapsed * 1e3, 3)},
            )  # fmt: skip
            request_id_var.reset(token)

    async def _check_body(
        self, method: str, path: str, headers: dict[str, str], receive: Receive
    ) -> tuple[Problem | None, Receive]:
        """Refuse a body that is too large or not JSON; return a receive that replays it."""
        if method not in _BODY_METHODS:
            return None, receive
        limit = self.max_body_bytes
        too_large = Problem(
            413, "body-too-large", f"The request body exceeds {limit} bytes.",
            ((("body",), "body_too_large", f"at most {limit} bytes are accepted"),),
        )  # fmt: skip
        length = headers.get("content-length", "")
        if length.isdigit() and int(length) > limit:
            return too_large, receive
        if path in self.json_paths and not _is_json(headers.get("content-type", "")):
            got = headers.get("content-type") or "none"
            return Problem(
                415, "unsupported-media-type",
                f"The body must be application/json (got {got}).",
                ((("header", "content-type"), "unsupported_media_type",
                  "send Content-Type: application/json"),),
                (("Accept-Post", "application/json"),),
            ), receive  # fmt: skip
        # No trustworthy length (chunked): read up to the limit, then replay what was read.
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                break
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                return too_large, receive
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        replayed = False

        async def replay() -> AsgiMessage:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        return None, replay
