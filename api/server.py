"""The HTTP/1.1 server below the app: uvicorn's h11 protocol with a request-head timeout, and
problem+json for the errors the server itself writes.

uvicorn bounds an idle keep-alive connection (``timeout_keep_alive``) and the size of a request
head (h11's ``max_incomplete_event_size``, 16 KiB), but not the time a client may take to send
that head: a client sending one byte a second holds its connection for hours. Its own answer to
malformed HTTP is a text/plain 400. Both are written by the protocol class, before any ASGI
app runs, so they are fixed here, in a subclass that ``python -m api`` passes to uvicorn as
``http=``. The body's timeout and size are the app's (:class:`api.middleware.RequestGuard`).
"""

from __future__ import annotations

import asyncio
import json
import logging
import uuid
from collections.abc import Callable
from http import HTTPStatus
from typing import cast

import h11
from h11._connection import DEFAULT_MAX_INCOMPLETE_EVENT_SIZE
from uvicorn.protocols.http.h11_impl import H11Protocol

from .errors import PROBLEM_MEDIA_TYPE, Problem, problem_body

log = logging.getLogger("api.server")

#: The answer to bytes that are not an HTTP/1.1 request (h11 refused them).
MALFORMED_HTTP = Problem(
    400, "malformed-http", "The request is not valid HTTP/1.1; the connection is closed.",
    ((("request",), "malformed_http", "the request line or a header could not be parsed"),),
)  # fmt: skip


def head_too_large_problem(max_head_bytes: int) -> Problem:
    """431: the request head is longer than ``max_head_bytes``."""
    msg = f"the request line and headers may take at most {max_head_bytes} bytes"
    return Problem(
        431, "header-too-large",
        f"The request line and headers exceed {max_head_bytes} bytes; the connection is closed.",
        ((("request",), "header_too_large", msg),),
    )  # fmt: skip


def head_timeout_problem(header_timeout_s: float) -> Problem:
    """408: the request head did not arrive within ``header_timeout_s`` [s]."""
    msg = f"the request line and headers must arrive within {header_timeout_s:.3g} s"
    return Problem(
        408, "header-timeout",
        f"The request line and headers did not arrive within {header_timeout_s:.3g} s; "
        "the connection is closed.",
        ((("request",), "header_timeout", msg),),
    )  # fmt: skip


def raw_problem(p: Problem) -> bytes:
    """A complete HTTP/1.1 response carrying ``p``, closing the connection.

    Written straight to the transport: it answers bytes that never became a request (h11
    cannot send a response before it has parsed one), so it carries a request id of its own.
    """
    rid = uuid.uuid4().hex
    body = problem_body(p)
    body["request_id"] = rid
    data = json.dumps(body, separators=(",", ":")).encode()
    head = [
        f"HTTP/1.1 {p.status} {HTTPStatus(p.status).phrase}",
        f"content-type: {PROBLEM_MEDIA_TYPE}",
        f"content-length: {len(data)}",
        "connection: close",
        f"x-request-id: {rid}",
        *(f"{k}: {v}" for k, v in p.headers),
    ]
    return ("\r\n".join(head) + "\r\n\r\n").encode("latin-1") + data


class _LingeringTransport:
    """The connection's transport, whose close lingers while the client may still be sending.

    A refusal sent before the request was read (413 from Content-Length, 415, a malformed
    head) closes the connection. Closing a socket with unread input makes the kernel answer the
    client's next bytes with a reset, and a reset makes the client's kernel drop the answer it
    has not read yet: a proxy sending the body it buffered then sees a broken upstream (502)
    instead of the 413. So, like nginx's ``lingering_close``, the write side is shut first
    (the answer, then EOF), and what the client still sends is read and dropped until it
    closes too or ``linger_s`` passes.
    """

    def __init__(
        self, transport: asyncio.Transport, linger_s: float, sending: Callable[[], bool]
    ) -> None:
        self._transport, self.linger_s, self._sending = transport, linger_s, sending
        self.lingering = False
        self._timer: asyncio.TimerHandle | None = None

    def __getattr__(self, name: str) -> object:
        return getattr(self._transport, name)

    def is_closing(self) -> bool:
        """Whether the connection is closing, lingering included (nothing more is written)."""
        return self.lingering or self._transport.is_closing()

    def close(self, linger: bool | None = None) -> None:
        """Close now, or (``linger``) after the answer, the client's EOF or ``linger_s``.

        Args:
            linger: Whether to linger; None (uvicorn's own calls): when the client is still
                sending its request body.
        """
        if self.lingering:
            return
        real = self._transport
        if linger is None:
            linger = self._sending()
        if not linger or real.is_closing() or not real.can_write_eof():
            self.cancel()
            real.close()
            return
        self.lingering = True
        real.write_eof()  # after what is buffered: the answer
        real.resume_reading()
        self._timer = asyncio.get_running_loop().call_later(self.linger_s, real.close)

    def cancel(self) -> None:
        """Drop the linger timer (the connection is gone)."""
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None


class ProblemH11Protocol(H11Protocol):
    """uvicorn's h11 protocol with a request-head timeout and size, and problem+json
    400/408/431.

    Use :func:`h11_protocol` to make one with a timeout; this base class uses 10 s.

    Attributes:
        header_timeout_s: Time allowed for a complete request head, counted from the
            connection's opening or from the end of the previous response [s].
    """

    header_timeout_s: float = 10.0
    #: Longest time a closing connection goes on reading what its client still sends [s].
    linger_s: float = 2.0
    _head_timer: asyncio.TimerHandle | None = None
    _lingering: _LingeringTransport | None = None

    def data_received(self, data: bytes) -> None:
        """Refuse a request head longer than h11's limit, however it arrives.

        h11 refuses a head only while it is incomplete and longer than its limit; one that
        arrives whole in a single read (up to 256 KiB from asyncio) would pass.
        """
        if self._lingering is not None and self._lingering.lingering:
            return  # the answer is sent: what follows is read only to be dropped
        if self.conn.their_state is h11.IDLE:
            limit = self.config.h11_max_incomplete_event_size or DEFAULT_MAX_INCOMPLETE_EVENT_SIZE
            pending = self.conn.trailing_data[0] + data
            if len(pending) > limit and b"\r\n\r\n" not in pending[: limit + 4]:
                self._disarm_head_timer()
                if not self.transport.is_closing():
                    self.transport.write(raw_problem(head_too_large_problem(limit)))
                    self._close(linger=True)
                return
        super().data_received(data)

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        """Wrap the transport (see :class:`_LingeringTransport`); start the head timer."""
        self._lingering = _LingeringTransport(
            transport, self.linger_s, lambda: self.conn.their_state is h11.SEND_BODY
        )
        super().connection_made(cast(asyncio.Transport, self._lingering))
        self._arm_head_timer()

    def connection_lost(self, exc: Exception | None) -> None:
        """Drop the timers with the connection."""
        self._disarm_head_timer()
        if self._lingering is not None:
            self._lingering.cancel()
            self._lingering.lingering = False  # uvicorn's own close below is a real one
        super().connection_lost(exc)

    def _close(self, *, linger: bool) -> None:
        if self._lingering is not None:
            self._lingering.close(linger=linger)
        else:
            self.transport.close()

    def on_response_complete(self) -> None:
        """Start the head timer of the next request on this connection.

        Armed before uvicorn handles a pipelined request that may already be buffered: the
        timer only acts while h11 is still waiting for a request head, so an early start is
        harmless. An idle connection is closed sooner by uvicorn's keep-alive timeout.
        """
        self._arm_head_timer()
        super().on_response_complete()

    def _arm_head_timer(self) -> None:
        self._disarm_head_timer()
        self._head_timer = self.loop.call_later(self.header_timeout_s, self._head_timed_out)

    def _disarm_head_timer(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None

    def _head_timed_out(self) -> None:
        self._head_timer = None
        # Past the head (their_state SEND_BODY, DONE, ...) the body timeout of the app applies.
        if self.transport.is_closing() or self.conn.their_state is not h11.IDLE:
            return
        if not self.conn.trailing_data[0]:
            # Not a byte of a request yet: an idle connection, closed without an answer that
            # a client could take for the answer to a request it is sending right now.
            self.transport.close()
            return
        log.warning(
            "request head not received in time",
            extra={"client": self.client, "header_timeout_s": self.header_timeout_s},
        )
        self.transport.write(raw_problem(head_timeout_problem(self.header_timeout_s)))
        self.transport.close()

    def send_400_response(self, msg: str) -> None:
        """Answer bytes h11 could not parse with a problem+json 400 and close.

        Args:
            msg: uvicorn's log message (unused: the problem says the same for a client).
        """
        self._disarm_head_timer()
        # Not once a response has started on the connection: the bytes would land inside it.
        if not self.transport.is_closing() and self.conn.our_state in (h11.IDLE, h11.SEND_RESPONSE):
            self.transport.write(raw_problem(MALFORMED_HTTP))
        self._close(linger=True)


def h11_protocol(header_timeout_s: float) -> type[H11Protocol]:
    """The protocol class to pass to uvicorn as ``http=``, with the given head timeout [s]."""
    return type("ProblemH11Protocol", (ProblemH11Protocol,), {"header_timeout_s": header_timeout_s})
