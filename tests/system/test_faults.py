"""Worker faults on the real server: a pool process killed with SIGKILL.

The request a dead worker was serving gets a 503 problem document at once (not a hang, not a
traceback); pebble replaces that worker alone, and the next requests are served. The kill lands
on the worker that is running a plan made slow on purpose (a helix sampled every 0.03 mm,
about 0.9 s of planning): the one whose CPU time grows. A worker killed while no job runs
makes pebble mark its whole pool broken: the service replaces the pool (both processes).
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from live_server import LiveServer, is_running, live_server, pool_workers, shipped_example

pytestmark = pytest.mark.system

PROBLEM = "application/problem+json"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A server with 2 workers."""
    log = tmp_path_factory.mktemp("faults") / "server.log"
    with live_server(log, HIIKA_WORKERS="2", HIIKA_QUEUE_LIMIT="4") as s:
        yield s


def _slow_plan(base: str) -> dict[str, Any]:
    return {**shipped_example(base, "helix"), "deadline_s": 30.0, "sample_period": 0.002,
            "interpolation": {"densify": True, "max_step_translation": 0.00003,
                              "max_step_rotation": 0.01}}  # fmt: skip


def _quick_plan(base: str) -> dict[str, Any]:
    # The longest deadline the server allows: sent to a replacement pool, the job waits for
    # its processes to start (imports, IK kernels from numba's cache), seconds on a busy machine.
    return {**shipped_example(base, "square"), "deadline_s": 30.0}


def _in_flight(base: str) -> int:
    r = httpx.get(f"{base}/readyz", timeout=5)
    return r.json().get("in_flight", 0) if r.status_code == 200 else 0


def _cpu_ticks(pid: int) -> int:
    """User plus system CPU time of a process [clock ticks], from /proc (Linux)."""
    stat = (Path("/proc") / str(pid) / "stat").read_text()
    fields = stat[stat.rindex(")") + 2 :].split()
    return int(fields[11]) + int(fields[12])  # utime, stime: fields 14 and 15 of stat


def _wait_workers(server: LiveServer, n: int, timeout: float = 60.0) -> list[int]:
    end = time.monotonic() + timeout
    while True:
        pids = pool_workers(server.proc.pid)
        if len(pids) == n:
            return pids
        assert time.monotonic() < end, f"expected {n} workers, found {pids}"
        time.sleep(0.1)


def _assert_worker_died(resp: httpx.Response) -> dict[str, Any]:
    assert resp.status_code == 503, resp.text
    assert resp.headers["content-type"].startswith(PROBLEM)
    assert int(resp.headers["retry-after"]) >= 1
    body = resp.json()
    assert body["status"] == 503
    assert body["type"].endswith("/worker-died")
    assert [e["loc"] for e in body["errors"]] == [["server"]]
    assert body["errors"][0]["type"] == "worker_died"
    assert "Traceback" not in resp.text
    return body


def test_a_worker_killed_during_a_plan_fails_that_request_with_a_problem(
    server: LiveServer,
) -> None:
    """The worker running the plan (its CPU time grows while the other's does not) is killed.

    No timing: the answer is a 503 "worker died", which only the death can produce. Had the
    service missed the death, the request would come back 504 from the pool's own timeout
    (deadline 30 s + 2 s); had the kill come after the plan, 200.
    """
    server.wait_ready(timeout=60)
    old = _wait_workers(server, 2)
    doc = _slow_plan(server.base)
    idle = {pid: _cpu_ticks(pid) for pid in old}
    result: dict[str, Any] = {}

    def send() -> None:
        result["resp"] = httpx.post(f"{server.base}/v1/plan", json=doc, timeout=120,
                                    headers={"x-request-id": "fault-during-plan"})  # fmt: skip

    thread = threading.Thread(target=send)
    thread.start()
    busy: list[int] = []
    while not busy:
        assert thread.is_alive(), "the plan finished before its worker was seen planning"
        # 20 ticks (200 ms at the usual 100 Hz) of CPU: planning, not a wake-up nor the
        # parse of the request (a plan is two jobs, which may run on different workers).
        busy = [pid for pid in old if _cpu_ticks(pid) - idle[pid] >= 20]
        time.sleep(0.005)
    r = httpx.get(f"{server.base}/readyz", timeout=5)
    assert r.status_code == 200 and r.json()["in_flight"] == 1, (r.text, result)
    os.kill(busy[0], signal.SIGKILL)
    thread.join()  # httpx's timeout (120 s) is the guard against a hang

    assert "resp" in result, "the request got no answer after its worker died"
    body = _assert_worker_died(result["resp"])
    assert body["request_id"] == "fault-during-plan"
    assert result["resp"].headers["x-request-id"] == "fault-during-plan"

    # The dead worker is replaced: ready again; the other worker keeps its pid.
    server.wait_ready(timeout=60)
    # The failed job's slot is free again (nothing else is in flight): no count leaks.
    assert _in_flight(server.base) == 0
    assert "hiika_jobs_in_flight 0.0" in httpx.get(f"{server.base}/metrics", timeout=5).text
    new = _wait_workers(server, 2)
    assert busy[0] not in new and not is_running(busy[0])
    assert set(old) - {busy[0]} <= set(new), (old, new)
    with httpx.Client(base_url=server.base, timeout=60) as c:
        statuses = [c.post("/v1/plan", json=_quick_plan(server.base)).status_code
                    for _ in range(4)]  # fmt: skip
    assert statuses == [200] * 4

    lines = [json.loads(x) for x in server.log.read_text().splitlines() if x.startswith("{")]
    assert any("worker process died" in x["msg"] for x in lines)


def test_a_worker_killed_while_idle_costs_no_request(server: LiveServer) -> None:
    server.wait_ready(timeout=60)
    old = _wait_workers(server, 2)
    os.kill(old[1], signal.SIGKILL)
    while is_running(old[1]):
        time.sleep(0.01)
    # No plan is sent: /readyz notices the broken pool by itself and replaces it.
    server.wait_ready(timeout=60)
    new = _wait_workers(server, 2)
    assert not set(new) & set(old)
    resp = httpx.post(f"{server.base}/v1/plan", json=_quick_plan(server.base), timeout=60)
    assert resp.status_code == 200, resp.text


def test_a_request_sent_right_after_an_idle_kill_is_served(server: LiveServer) -> None:
    server.wait_ready(timeout=60)
    old = _wait_workers(server, 2)
    os.kill(old[0], signal.SIGKILL)
    # pebble marks the pool broken, and the service's watchdog replaces it, stopping its other
    # process: once both are gone, the pool knows (a request sent in the instant before that
    # gets the 503 of the first test).
    while any(is_running(p) for p in old):
        time.sleep(0.01)
    # No /readyz in between: the job goes to the replacement pool, and waits for it to warm up.
    resp = httpx.post(f"{server.base}/v1/plan", json=_quick_plan(server.base), timeout=60)
    assert resp.status_code == 200, resp.text[:300]
    server.wait_ready(timeout=60)
    assert not set(_wait_workers(server, 2)) & set(old)
