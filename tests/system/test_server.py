"""The real server: uvicorn in a subprocess on a free loopback port, driven over HTTP."""

from __future__ import annotations

import json
import re
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from live_server import live_server, shipped_example

from tests.api.api_helpers import land_in_stage

pytestmark = pytest.mark.system

PROBLEM = "application/problem+json"

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def server(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[str, subprocess.Popen, Path]]:
    """A running server with 2 workers: (base URL, process, its log file)."""
    log = tmp_path_factory.mktemp("server") / "server.log"
    with live_server(log, HIIKA_WORKERS="2", HIIKA_QUEUE_LIMIT="8") as srv:
        yield srv.base, srv.proc, srv.log


def _slow_plan(base: str) -> dict[str, Any]:
    """The shipped helix sampled every 0.25 mm: a plan that keeps a worker busy for a while."""
    return {**shipped_example(base, "helix"), "sample_period": 0.002,
            "interpolation": {"densify": True, "max_step_translation": 0.00025,
                              "max_step_rotation": 0.01}}  # fmt: skip


def _in_flight(c: httpx.Client) -> int:
    return int(c.get("/readyz").json()["in_flight"])


def test_plans_the_square_over_http(server: tuple[str, subprocess.Popen, Path]) -> None:
    base, _, _ = server
    doc = shipped_example(base, "square")
    resp = httpx.post(f"{base}/v1/plan", json=doc, timeout=60,
                      headers={"x-request-id": "system-test-1"})  # fmt: skip
    assert resp.status_code == 200, resp.text
    assert resp.headers["x-request-id"] == "system-test-1"
    body = resp.json()
    assert len(body["waypoint_times"]) == len(doc["waypoints"])
    assert len(body["time_from_start"]) == len(body["positions"]) > 1


def test_health_answers_while_plans_run(server: tuple[str, subprocess.Popen, Path]) -> None:
    """Health probes are answered while every worker is busy planning.

    Proof by order, not by latency: ``/readyz`` counting every plan in flight before a probe is
    sent and again after it is answered means the probe was sent and answered while all the
    plans were in flight, one per worker (a plan, once admitted, only leaves the count by
    finishing). Health that waited for planning (on the event loop, or queued behind the
    workers) could only be answered once a plan had finished. How long a probe takes is
    measured by ``benchmarks/load_test.py``, not asserted here.
    """
    base, _, _ = server
    doc = _slow_plan(base)
    n_plans = 2  # the workers
    statuses: list[int] = []

    def one_plan() -> None:
        with httpx.Client(base_url=base, timeout=120) as c:
            statuses.append(c.post("/v1/plan", json=doc).status_code)

    threads = [threading.Thread(target=one_plan) for _ in range(n_plans)]
    for t in threads:
        t.start()
    answered_during = 0
    with httpx.Client(base_url=base, timeout=30) as c:
        while answered_during < 3 and any(t.is_alive() for t in threads):
            before = _in_flight(c)
            assert c.get("/healthz").status_code == 200
            if before == _in_flight(c) == n_plans:
                answered_during += 1
    for t in threads:
        t.join()
    assert statuses == [200] * n_plans
    assert answered_during == 3, "health was not answered while the plans were in flight"


def test_a_deadline_expiring_in_the_jerk_stage_is_a_504(
    server: tuple[str, subprocess.Popen, Path],
) -> None:
    """Over real HTTP: a deadline that passes inside the jerk stage (found by searching the
    deadline, see ``land_in_stage``) is answered 504 problem+json naming the stage, not 422."""
    base, _, _ = server
    heavy = {**shipped_example(base, "circle"), "interpolation": {
        "densify": True, "max_step_translation": 0.00025, "max_step_rotation": 0.01}}  # fmt: skip
    answers: dict[float, httpx.Response] = {}
    with httpx.Client(base_url=base, timeout=60) as c:
        assert c.post("/v1/plan", json=heavy).status_code == 200  # warm caches
        t0 = time.perf_counter()
        assert c.post("/v1/plan", json=heavy).status_code == 200
        longest = 3.0 * (time.perf_counter() - t0)

        def outcome(d: float) -> str | None:
            resp = answers[d] = c.post("/v1/plan", json={**heavy, "deadline_s": d})
            if resp.status_code == 200:
                return None
            assert resp.status_code == 504, resp.text
            named = re.search(r"stage '(\w+)'", resp.json()["detail"])
            return "before" if named is None else named.group(1)

        d, probes = land_in_stage("jerk", outcome, longest)
    assert d is not None, f"no deadline expired in the jerk stage; probes (d, stage): {probes}"
    resp = answers[d]
    assert resp.headers["content-type"].startswith(PROBLEM)
    body = resp.json()
    assert body["status"] == 504 and body["type"].endswith("/deadline")
    assert body["errors"] == [{"loc": ["body", "deadline_s"], "type": "deadline_exceeded",
                               "msg": "the planning deadline passed during stage 'jerk'"}]


def test_logs_are_json_lines_with_request_ids(server: tuple[str, subprocess.Popen, Path]) -> None:
    base, _, log = server
    httpx.get(f"{base}/healthz", headers={"x-request-id": "trace-me"}, timeout=10)
    time.sleep(0.2)
    lines = [json.loads(x) for x in log.read_text().splitlines() if x.startswith("{")]
    assert any(x.get("request_id") == "trace-me" and x.get("path") == "/healthz" for x in lines)
    assert all("request_id" in x for x in lines)


def test_sigterm_stops_the_server_and_frees_the_port(
    server: tuple[str, subprocess.Popen, Path],
) -> None:
    base, proc, log = server
    port = int(base.rsplit(":", 1)[1])
    proc.send_signal(signal.SIGTERM)
    # uvicorn shuts down gracefully, then re-raises the signal it caught: the service's own
    # handler makes that a clean exit (not -15, which an init reports as status 143).
    assert proc.wait(timeout=30) == 0
    msgs = [json.loads(x).get("msg") for x in log.read_text().splitlines() if x.startswith("{")]
    assert "stopped" in msgs, "the lifespan did not run to its end (pool not shut down)"
    # No orphaned worker keeps the listening socket (the fork start method did).
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
