"""The HTTP edge of the real server, attacked over raw sockets on loopback.

Slow clients (a request head or body sent byte by byte, a chunked body that never ends) are cut
off after the configured read timeouts; a body announced as too large is refused before it is
sent; malformed HTTP, a refused CORS preflight, unknown paths and a passed deadline are answered
with problem+json. The server runs with short timeouts (1 s for the head, 1.5 s for the body) so
that each bound is checked in a few seconds; the bounds asserted are the timeout plus a margin
for a loaded machine, never a speed.
"""

from __future__ import annotations

import json
import select
import selectors
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest
from live_server import HOST, LiveServer, live_server, shipped_example

from api.errors import deadline_problem
from planner import DEADLINE_STAGES

pytestmark = pytest.mark.system

PROBLEM = "application/problem+json"
HEADER_TIMEOUT_S = 1.0
BODY_TIMEOUT_S = 1.5
#: A plan's deadline, set as the server's cap so that every plan passes it.
DEADLINE_S = 1e-6
#: Allowance on top of a timeout for a loaded machine: a connection held this much past its
#: timeout has not been cut off by it.
MARGIN_S = 3.0
ORIGIN = "http://cell.local"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """The real server, one worker, short read timeouts, CORS for one origin, a tiny deadline."""
    log = tmp_path_factory.mktemp("edge") / "server.log"
    env = {
        "HIIKA_WORKERS": "1",
        "HIIKA_HEADER_TIMEOUT_S": str(HEADER_TIMEOUT_S),
        "HIIKA_BODY_TIMEOUT_S": str(BODY_TIMEOUT_S),
        "HIIKA_CORS_ORIGINS": json.dumps([ORIGIN]),
        "HIIKA_DEFAULT_DEADLINE_S": str(DEADLINE_S),
        "HIIKA_MAX_DEADLINE_S": str(DEADLINE_S),
    }
    with live_server(log, **env) as srv:
        yield srv


@dataclass
class Answer:
    """What a raw connection got back: the response (if any), and when the server closed."""

    status: int | None
    headers: dict[str, str]
    body: bytes
    closed_after_s: float

    def problem(self) -> dict[str, Any]:
        """The problem document, after checking the media type."""
        assert self.headers.get("content-type", "").startswith(PROBLEM), self
        doc: dict[str, Any] = json.loads(self.body)
        assert doc["status"] == self.status
        assert doc["errors"] and all(set(e) == {"loc", "type", "msg"} for e in doc["errors"])
        return doc


def _port(server: LiveServer) -> int:
    return int(server.base.rsplit(":", 1)[1])


def _parse(raw: bytes) -> tuple[int | None, dict[str, str], bytes]:
    head, sep, body = raw.partition(b"\r\n\r\n")
    if not sep:
        return None, {}, b""
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    headers = {}
    for line in lines[1:]:
        name, _, value = line.partition(":")
        headers[name.strip().lower()] = value.strip()
    return status, headers, body


def _until_closed(sock: socket.socket, started: float, limit_s: float) -> Answer:
    """Read until the server closes the connection (or ``limit_s`` passes: then fail)."""
    raw = b""
    sock.settimeout(0.1)
    while True:
        try:
            data = sock.recv(65536)
        except TimeoutError:
            assert time.monotonic() - started < limit_s, f"still open after {limit_s} s: {raw!r}"
            continue
        except ConnectionResetError:
            data = b""
        if not data:
            status, headers, body = _parse(raw)
            return Answer(status, headers, body, time.monotonic() - started)
        raw += data


def _send_and_wait(server: LiveServer, data: bytes, limit_s: float = 30.0) -> Answer:
    started = time.monotonic()  # before the server can have started its timer
    with socket.create_connection((HOST, _port(server))) as sock:
        sock.sendall(data)
        return _until_closed(sock, started, limit_s)


def _trickle(server: LiveServer, n: int, prefix: bytes, drip: bytes, limit_s: float) -> list[float]:
    """Open ``n`` connections; send ``prefix`` on each, then one byte of ``drip`` per connection
    every 0.2 s (never the whole of it); return when each was closed by the server [s after
    it was opened]. Fails when any connection is still open ``limit_s`` after it was opened."""
    sel = selectors.DefaultSelector()
    socks = []
    started: dict[socket.socket, float] = {}
    for _ in range(n):
        opened = time.monotonic()  # before the server can have started its timer
        s = socket.create_connection((HOST, _port(server)))
        started[s] = opened
        socks.append(s)
        s.sendall(prefix)
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ)
    closed: dict[socket.socket, float] = {}
    sent = 0
    next_drip = time.monotonic()
    try:
        while len(closed) < n:
            now = time.monotonic()
            if now >= next_drip:
                for s in socks:
                    if s not in closed:
                        try:
                            s.send(drip[sent % len(drip) : sent % len(drip) + 1])
                        except OSError:  # closed under us: the read below sees it
                            pass
                sent += 1
                next_drip = now + 0.2
            for key, _ in sel.select(timeout=0.05):
                s = key.fileobj
                assert isinstance(s, socket.socket)
                try:
                    data = s.recv(65536)
                except BlockingIOError:
                    continue
                except ConnectionResetError:
                    data = b""
                if not data:
                    closed[s] = time.monotonic() - started[s]
                    sel.unregister(s)
            open_for = [time.monotonic() - started[s] for s in socks if s not in closed]
            assert max(open_for, default=0.0) < limit_s, (
                f"{len(open_for)} of {n} connections still open after {limit_s} s"
            )
    finally:
        sel.close()
        for s in socks:
            s.close()
    return sorted(closed.values())


# --- slow clients ------------------------------------------------------------------------------


def test_a_request_head_that_does_not_arrive_in_time_gets_408_and_is_closed(
    server: LiveServer,
) -> None:
    answer = _send_and_wait(server, b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Pad: aaa")
    assert answer.status == 408
    assert answer.problem()["errors"][0]["type"] == "header_timeout"
    assert answer.headers["connection"] == "close"
    assert HEADER_TIMEOUT_S <= answer.closed_after_s < HEADER_TIMEOUT_S + MARGIN_S


def test_a_connection_that_never_sends_anything_is_closed_without_an_answer(
    server: LiveServer,
) -> None:
    with socket.create_connection((HOST, _port(server))) as sock:
        answer = _until_closed(sock, time.monotonic(), HEADER_TIMEOUT_S + MARGIN_S)
    assert answer.status is None and answer.body == b""  # nothing asked, nothing answered
    assert answer.closed_after_s >= HEADER_TIMEOUT_S


def test_200_connections_sending_their_heads_byte_by_byte_are_all_cut_off(
    server: LiveServer,
) -> None:
    head = b"GET /healthz HTTP/1.1\r\nHost: x\r\n" + b"X-Pad: " + b"a" * 4000
    closed = _trickle(server, 200, b"G", head[1:], HEADER_TIMEOUT_S + MARGIN_S)
    assert len(closed) == 200
    assert closed[0] >= HEADER_TIMEOUT_S  # none of them was refused before its time
    # The server still serves while it cuts them off.
    assert httpx.get(f"{server.base}/healthz", timeout=10).status_code == 200


def test_a_slow_head_on_a_kept_alive_connection_is_cut_off_too(server: LiveServer) -> None:
    with socket.create_connection((HOST, _port(server))) as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        sock.settimeout(10)
        first = sock.recv(65536)
        assert first.startswith(b"HTTP/1.1 200"), first
        started = time.monotonic()
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHo")
        answer = _until_closed(sock, started, HEADER_TIMEOUT_S + MARGIN_S)
    assert answer.status == 408
    answer.problem()


def test_a_body_sent_byte_by_byte_gets_408_within_the_body_timeout(server: LiveServer) -> None:
    head = (b"POST /v1/fk HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Content-Length: 1000\r\n\r\n")  # fmt: skip
    with socket.create_connection((HOST, _port(server))) as sock:
        sock.sendall(head)
        started = time.monotonic()
        # One byte every 0.2 s until the server has something to say.
        while not select.select([sock], [], [], 0.2)[0]:
            assert time.monotonic() - started < BODY_TIMEOUT_S + MARGIN_S
            sock.sendall(b" ")
        answer = _until_closed(sock, started, BODY_TIMEOUT_S + MARGIN_S)
    assert answer.status == 408
    err = answer.problem()["errors"][0]
    assert (err["loc"], err["type"]) == (["body"], "body_timeout")
    assert BODY_TIMEOUT_S <= answer.closed_after_s < BODY_TIMEOUT_S + MARGIN_S


def test_100_slow_bodies_are_all_cut_off(server: LiveServer) -> None:
    head = (b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Content-Length: 100000\r\n\r\n")  # fmt: skip
    closed = _trickle(server, 100, head, b"[" * 1000, BODY_TIMEOUT_S + MARGIN_S)
    assert len(closed) == 100
    assert closed[0] >= BODY_TIMEOUT_S
    assert httpx.get(f"{server.base}/healthz", timeout=10).status_code == 200


def test_a_chunked_body_without_its_final_chunk_is_cut_off(server: LiveServer) -> None:
    answer = _send_and_wait(
        server,
        b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Transfer-Encoding: chunked\r\n\r\n5\r\n{\"a\":\r\n",
    )
    assert answer.status == 408
    assert answer.problem()["errors"][0]["type"] == "body_timeout"
    assert BODY_TIMEOUT_S <= answer.closed_after_s < BODY_TIMEOUT_S + MARGIN_S


# --- size --------------------------------------------------------------------------------------


def test_a_100_mb_body_is_refused_from_its_content_length_before_it_is_sent(
    server: LiveServer,
) -> None:
    # Only 10 of the 100 MB are ever sent: an answer proves the server did not wait for the rest,
    # and a 413 (not a 408) that it did not wait for the body timeout either.
    answer = _send_and_wait(
        server,
        b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Content-Length: 100000000\r\n\r\n{\"robot\":",
    )
    assert answer.status == 413
    err = answer.problem()["errors"][0]
    assert (err["loc"], err["type"]) == (["body"], "body_too_large")
    assert answer.headers["connection"] == "close"


def test_a_chunked_body_over_the_limit_gets_413_after_the_client_sent_it_all(
    server: LiveServer,
) -> None:
    # The server answers once 2 000 000 bytes are read and drops the rest it is still sent,
    # so a client (or a proxy) that sends its whole body reads the 413, not a reset.
    chunk = b" " * 65_536
    data = b"".join(b"%x\r\n%s\r\n" % (len(chunk), chunk) for _ in range(128)) + b"0\r\n\r\n"
    answer = _send_and_wait(
        server,
        b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Transfer-Encoding: chunked\r\n\r\n" + data,
    )
    assert answer.status == 413
    assert answer.problem()["errors"][0]["type"] == "body_too_large"


def test_a_body_with_the_wrong_media_type_is_refused_and_the_connection_closed(
    server: LiveServer,
) -> None:
    # A chunked body that never ends, refused for its type: nothing of it is read, so the
    # connection is closed rather than drained.
    answer = _send_and_wait(
        server,
        b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: text/plain\r\n"
        b"Transfer-Encoding: chunked\r\n\r\n5\r\nhello\r\n",
    )
    assert answer.status == 415
    answer.problem()
    assert answer.headers["connection"] == "close"


# --- problem+json for every error --------------------------------------------------------------


@pytest.mark.parametrize(
    "raw",
    [
        b"GARBAGE\x01 / HTTP/1.1\r\n\r\n",
        b"GET / HTTP/1.1\r\nHost: x\r\nno colon here\r\n\r\n",
        b"POST /v1/fk HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Transfer-Encoding: chunked\r\n\r\nzz\r\n{}\r\n0\r\n\r\n",
        b"GET / HTTP/1.1\r\nHost: x\r\nContent-Length: 3\r\nContent-Length: 4\r\n\r\nabcd",
    ],
    ids=["request-line", "header-line", "chunk-size", "two-lengths"],
)
def test_malformed_http_gets_a_problem_400(server: LiveServer, raw: bytes) -> None:
    answer = _send_and_wait(server, raw)
    assert answer.status == 400
    doc = answer.problem()
    assert doc["request_id"] == answer.headers["x-request-id"]
    assert answer.closed_after_s < HEADER_TIMEOUT_S + MARGIN_S


@pytest.mark.parametrize("pieces", [1, 20], ids=["one-write", "in-pieces"])
def test_a_request_head_over_16_kib_gets_a_problem_431(server: LiveServer, pieces: int) -> None:
    # Every piece is sent, after the answer too: the server reads what follows its answer
    # before it closes (a close with unread input would reset the connection, and the reset
    # would drop the answer before the client reads it).
    head = b"GET / HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 20_000 + b"\r\n\r\n"
    with socket.create_connection((HOST, _port(server))) as sock:
        started = time.monotonic()
        step = -(-len(head) // pieces)
        for i in range(0, len(head), step):
            sock.sendall(head[i : i + step])
            time.sleep(0.01)
        answer = _until_closed(sock, started, HEADER_TIMEOUT_S + MARGIN_S)
    assert answer.status == 431
    assert answer.problem()["errors"][0]["type"] == "header_too_large"


@pytest.mark.parametrize(
    ("headers", "loc"),
    [
        ({"origin": "http://evil.example", "access-control-request-method": "POST"},
         ["header", "origin"]),
        ({"origin": ORIGIN, "access-control-request-method": "DELETE"},
         ["header", "access-control-request-method"]),
        ({"origin": ORIGIN, "access-control-request-method": "POST",
          "access-control-request-headers": "x-secret"},
         ["header", "access-control-request-headers"]),
    ],
    ids=["origin", "method", "headers"],
)  # fmt: skip
def test_a_refused_cors_preflight_is_a_problem(
    server: LiveServer, headers: dict[str, str], loc: list[str]
) -> None:
    resp = httpx.options(f"{server.base}/v1/plan", headers=headers, timeout=10)
    assert resp.status_code == 400
    assert resp.headers["content-type"].startswith(PROBLEM)
    assert loc in [e["loc"] for e in resp.json()["errors"]]
    assert "access-control-allow-origin" not in resp.headers or loc != ["header", "origin"]


def test_an_allowed_cors_preflight_still_passes(server: LiveServer) -> None:
    headers = {"origin": ORIGIN, "access-control-request-method": "POST",
               "access-control-request-headers": "content-type"}  # fmt: skip
    resp = httpx.options(f"{server.base}/v1/plan", headers=headers, timeout=10)
    assert resp.status_code == 200
    assert resp.headers["access-control-allow-origin"] == ORIGIN


@pytest.mark.parametrize(
    ("method", "path", "status"),
    [("GET", "/v1/nothing", 404), ("GET", "/static/nothing.js", 404), ("GET", "/v1/plan", 405),
     ("DELETE", "/healthz", 405)],
)  # fmt: skip
def test_unknown_paths_and_methods_are_problems(
    server: LiveServer, method: str, path: str, status: int
) -> None:
    resp = httpx.request(method, f"{server.base}{path}", timeout=10)
    assert resp.status_code == status
    assert resp.headers["content-type"].startswith(PROBLEM)


def test_a_passed_deadline_is_a_504_that_names_it(server: LiveServer) -> None:
    doc = shipped_example(server.base, "square")
    resp = httpx.post(f"{server.base}/v1/plan", json=doc, timeout=60)
    assert resp.status_code == 504, resp.text
    assert resp.headers["content-type"].startswith(PROBLEM)
    body = resp.json()
    assert ["body", "deadline_s"] in [e["loc"] for e in body["errors"]]
    # The sentence names the deadline and where it passed (waiting for a worker, or a stage).
    stages = ("queue", "worker", *DEADLINE_STAGES)
    sentences = {deadline_problem(DEADLINE_S, s).detail for s in stages}
    assert body["detail"] in sentences
    assert "1e-06 s" in body["detail"]


def test_the_server_log_names_the_cut_off_connections(server: LiveServer) -> None:
    lines = [json.loads(line) for line in Path(server.log).read_text().splitlines()
             if line.startswith("{")]  # fmt: skip
    msgs = {line["msg"] for line in lines}
    assert "request head not received in time" in msgs
    assert "request body not received in time" in msgs


# --- the document declares what the edge answers ----------------------------------------------


def test_every_operation_declares_what_the_edge_answers_it(server: LiveServer) -> None:
    """Each operation of the served document, asked with a head over 16 KiB and with a body
    over the limit, gets a status its own responses declare; a method a path does not have is
    a 405 whose Allow names exactly the document's methods of that path."""
    spec = httpx.get(f"{server.base}/openapi.json", timeout=10).json()
    for template, item in spec["paths"].items():
        path = template.replace("{name}", "paper-arm" if "robots" in template else "square")
        for method, op in item.items():
            declared = set(op["responses"])
            big_head = httpx.request(method.upper(), f"{server.base}{path}", timeout=10,
                                     headers={"X-Big": "a" * 20_000})  # fmt: skip
            big_body = httpx.request(method.upper(), f"{server.base}{path}", timeout=30,
                                     content=b" " * 2_100_000,
                                     headers={"Content-Type": "application/json"})  # fmt: skip
            for resp in (big_head, big_body):
                assert str(resp.status_code) in declared, (method, template, resp.status_code)
            assert (big_head.status_code, big_body.status_code) == (431, 413), (method, template)
        other = next(m for m in ("DELETE", "PUT", "PATCH") if m.lower() not in item)
        resp = httpx.request(other, f"{server.base}{path}", timeout=10)
        assert resp.status_code == 405, (other, template)
        allowed = {m.strip() for m in resp.headers["allow"].split(",")}
        assert allowed - {"HEAD"} == {m.upper() for m in item}, (template, allowed)
    media = httpx.post(f"{server.base}/v1/plan", content=b"x", timeout=10,
                       headers={"Content-Type": "text/plain"})  # fmt: skip
    assert media.status_code == 415 and media.headers["accept-post"] == "application/json"
    assert "Accept-Post" in spec["paths"]["/v1/plan"]["post"]["responses"]["415"]["headers"]
