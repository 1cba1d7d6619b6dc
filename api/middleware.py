"""The outermost ASGI layer: request id, access log, HTTP metrics, body size, body read time
and media type; and CORS whose refusal is a problem too.

It is plain ASGI (not ``BaseHTTPMiddleware``) so that it can refuse a body before it is read and
answer 413/415 as problem+json: Starlette's own body limit answers text/plain, outside the
exception handlers (see the service notes). The body is read here, whole, before any route
parses it: never more than ``max_body_bytes`` of it, and never for longer than
``body_timeout_s``. The request head's own timeout is the server's (:mod:`api.server`).
"""

from __future__ import annotations

import asyncio
import logging
import re
import time
import uuid
from collections.abc import Collection
from email.message import Message

from starlette.datastructures import Headers
from starlette.middleware.cors import CORSMiddleware
from starlette.responses import Response
from starlette.types import ASGIApp, Receive, Scope, Send
from starlette.types import Message as AsgiMessage

from .context import request_id_var
from .errors import Problem, problem_response
from .metrics import Metrics

log = logging.getLogger("api.access")

_SAFE_ID = re.compile(r"^[A-Za-z0-9._:-]{1,128}$")
_BODY_METHODS = frozenset({"POST", "PUT", "PATCH"})
#: Logged and counted for a request whose client went away before its body was complete: the
#: service answers nothing (nginx's code for the same).
CLIENT_GONE = 499
#: Added to a refusal sent before the body was read: the rest of it is not worth reading.
_CLOSE = ("Connection", "close")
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
        max_body_bytes: Larger bodies are answered 413 without being read further: at once
            when Content-Length says so, else as soon as the bytes read pass it.
        json_paths: Paths whose POST bodies must be ``application/json`` (else 415).
        body_timeout_s: Time the whole body may take to arrive after the head [s]; past it
            the answer is 408 and the connection is closed.
    """

    def __init__(
        self,
        app: ASGIApp,
        *,
        metrics: Metrics,
        max_body_bytes: int,
        json_paths: Collection[str],
        body_timeout_s: float = 30.0,
    ) -> None:
        """Wrap ``app``."""
        self.app, self.metrics = app, metrics
        self.max_body_bytes, self.json_paths = max_body_bytes, frozenset(json_paths)
        self.body_timeout_s = body_timeout_s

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
            if refusal is None:
                await self.app(scope, receive, send_tagged)
            elif refusal.status == CLIENT_GONE:
                status = CLIENT_GONE
            else:
                await problem_response(refusal, path)(scope, receive, send_tagged)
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
        """Refuse a body that is too large, too slow or not JSON; return a receive that
        replays it.

        Returns:
            The refusal (None: go on; status :data:`CLIENT_GONE`: the client disconnected, so
            there is no one to answer) and the receive the app is to use.
        """
        length = headers.get("content-length", "")
        # h11 frames a body by Content-Length or chunked Transfer-Encoding, nothing else.
        has_body = "transfer-encoding" in headers or (length.isdigit() and int(length) > 0)
        if not has_body and method not in _BODY_METHODS:
            return None, receive
        limit = self.max_body_bytes
        if length.isdigit() and int(length) > limit:
            return body_too_large(limit), receive
        if method in _BODY_METHODS and path in self.json_paths and not _is_json(
            headers.get("content-type", "")
        ):
            got = headers.get("content-type") or "none"
            return Problem(
                415, "unsupported-media-type",
                f"The body must be application/json (got {got}).",
                ((("header", "content-type"), "unsupported_media_type",
                  "send Content-Type: application/json"),),
                (("Accept-Post", "application/json"), *((_CLOSE,) if has_body else ())),
            ), receive  # fmt: skip
        # Read the body here, whatever its framing, up to the limit and within the time; then
        # replay what was read. A Content-Length that lies is h11's to refuse.
        loop = asyncio.get_running_loop()
        read_by = loop.time() + self.body_timeout_s
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            try:
                message = await asyncio.wait_for(receive(), max(0.0, read_by - loop.time()))
            except TimeoutError:
                log.warning("request body not received in time",
                            extra={"path": path, "received_bytes": size})  # fmt: skip
                return body_timeout(self.body_timeout_s, size), receive
            if message["type"] != "http.request":  # http.disconnect
                return Problem(CLIENT_GONE, "client-gone", "The client went away."), receive
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                return body_too_large(limit), receive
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


def body_too_large(limit: int) -> Problem:
    """413 for a body over ``limit`` bytes; the connection is closed after it."""
    return Problem(
        413, "body-too-large", f"The request body exceeds {limit} bytes.",
        ((("body",), "body_too_large", f"at most {limit} bytes are accepted"),), (_CLOSE,),
    )  # fmt: skip


def body_timeout(body_timeout_s: float, received: int) -> Problem:
    """408 for a body not complete ``body_timeout_s`` after the head; closes the connection."""
    msg = f"the body must arrive within {body_timeout_s:.3g} s of the headers"
    return Problem(
        408, "body-timeout",
        f"The request body did not arrive within {body_timeout_s:.3g} s "
        f"({received} bytes received); the connection is closed.",
        ((("body",), "body_timeout", msg),), (_CLOSE,),
    )  # fmt: skip


#: Starlette's names of what a preflight asked for and was refused, and where it was asked.
_PREFLIGHT_FIELDS = {
    "origin": ("header", "origin"),
    "method": ("header", "access-control-request-method"),
    "headers": ("header", "access-control-request-headers"),
    "private-network": ("header", "access-control-request-private-network"),
}


class ProblemCORSMiddleware(CORSMiddleware):
    """Starlette's CORS middleware, whose refusal of a preflight is a problem document.

    Starlette answers a refused preflight with text/plain "Disallowed CORS origin, method"
    (status 400); this answers the same status and CORS headers with problem+json whose
    ``errors`` name each refused request header.
    """

    def preflight_response(self, request_headers: Headers) -> Response:
        """Starlette's preflight answer; a refusal rewritten as problem+json."""
        resp = super().preflight_response(request_headers)
        if resp.status_code < 400:
            return resp
        # Starlette's body is "Disallowed CORS " followed by the refused items, ", "-separated.
        text = bytes(resp.body).decode("utf-8", "replace")
        names = text.removeprefix("Disallowed CORS ").split(", ")
        items = tuple(
            (_PREFLIGHT_FIELDS[n], "cors_refused",
             f"{_PREFLIGHT_FIELDS[n][1]} {request_headers.get(_PREFLIGHT_FIELDS[n][1], '')!r} "
             "is not allowed")
            for n in names if n in _PREFLIGHT_FIELDS
        ) or ((("header", "origin"), "cors_refused", text),)  # fmt: skip
        p = Problem(resp.status_code, "cors-refused",
                    "The CORS preflight request was refused: "
                    + "; ".join(m for _, _, m in items) + ".", items)  # fmt: skip
        out = problem_response(p)
        for key, value in resp.headers.items():  # the CORS headers Starlette chose (Vary, ...)
            if key not in ("content-type", "content-length"):
                out.headers[key] = value
        return out
