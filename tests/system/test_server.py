"""The real server: uvicorn in a subprocess on a free loopback port, driven over HTTP."""

from __future__ import annotations

import json
import signal
import socket
import statistics
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from live_server import live_server

from api.examples import TWO_POINTS, square

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def server(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[str, subprocess.Popen, Path]]:
    """A running server with 2 workers: (base URL, process, its log file)."""
    log = tmp_path_factory.mktemp("server") / "server.log"
    with live_server(log, HIIKA_WORKERS="2", HIIKA_QUEUE_LIMIT="8") as srv:
        yield srv.base, srv.proc, srv.log


def _request() -> dict:
    return square() or TWO_POINTS


def test_plans_the_square_over_http(server: tuple[str, subprocess.Popen, Path]) -> None:
    base, _, _ = server
    doc = _request()
    resp = httpx.post(f"{base}/v1/plan", json=doc, timeout=60,
                      headers={"x-request-id": "system-test-1"})  # fmt: skip
    assert resp.status_code == 200, resp.text
    assert resp.headers["x-request-id"] == "system-test-1"
    body = resp.json()
    assert len(body["waypoint_times"]) == len(doc["waypoints"])
    assert len(body["time_from_start"]) == len(body["positions"]) > 1


def test_health_answers_while_plans_run(server: tuple[str, subprocess.Popen, Path]) -> None:
    base, _, _ = server
    doc = _request()
    with httpx.Client(base_url=base, timeout=120) as c:
        single = []
        for _ in range(3):
            t0 = time.perf_counter()
            assert c.post("/v1/plan", json=doc).status_code == 200
            single.append(time.perf_counter() - t0)
    plan_time = statistics.median(single)

    n_plans = 6
    done: list[float] = []
    statuses: list[int] = []

    def one_plan() -> None:
        with httpx.Client(base_url=base, timeout=120) as c:
            statuses.append(c.post("/v1/plan", json=doc).status_code)
            done.append(time.perf_counter())

    threads = [threading.Thread(target=one_plan) for _ in range(n_plans)]
    for t in threads:
        t.start()
    time.sleep(min(0.2 * plan_time, 0.05))
    probes: list[tuple[float, float]] = []  # (latency, finished at)
    with httpx.Client(base_url=base, timeout=30) as c:
        while len(done) < n_plans and len(probes) < 500:
            t0 = time.perf_counter()
            assert c.get("/healthz").status_code == 200
            t1 = time.perf_counter()
            probes.append((t1 - t0, t1))
            time.sleep(0.01)
    for t in threads:
        t.join()
    assert statuses == [200] * n_plans
    assert probes, "no probe was sent while plans ran"
    last_plan = max(done)
    during = [lat for lat, at in probes if at < last_plan]
    assert during, "every probe finished after the last plan"
    # Health does not queue behind planning: a probe that waited for the planning work would
    # take at least a plan; the probes take a fraction of one (median, 90th percentile), and the
    # batch (6 plans on 2 workers, >= 3 plan times) saw probes answered before it finished. Not
    # the largest probe: with plans of ~30 ms, one probe that shares the 2 cores with 2 busy
    # workers and the responses' writes can take as long as a plan (seen once: 75 vs 57 ms).
    during.sort()
    p90 = during[int(0.9 * (len(during) - 1))]
    assert p90 < plan_time, (p90, plan_time, during)
    assert statistics.median(during) < 0.5 * plan_time, (statistics.median(during), plan_time)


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
    # uvicorn shuts down gracefully, then re-raises the signal it caught (exit status -15).
    assert proc.wait(timeout=30) in (0, -signal.SIGTERM)
    msgs = [json.loads(x).get("msg") for x in log.read_text().splitlines() if x.startswith("{")]
    assert "stopped" in msgs, "the lifespan did not run to its end (pool not shut down)"
    # No orphaned worker keeps the listening socket (the fork start method did).
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
