"""Fault isolation of the worker pool on the real server (2 workers, loopback).

- A worker killed with SIGKILL costs only the request it was running (503); the plan running on
  the other worker and the queued requests are served, and the dead worker is replaced.
- A job that overruns its deadline (its worker is stopped with SIGSTOP, so no deadline check
  inside the work can end it) is answered 504, its admission slot is free when the 504 is
  sent, and its worker is terminated and replaced.
- A job that needs more memory than a worker's address-space limit is a 4xx problem, the
  worker's peak memory stays under the limit, and the replica goes on serving.
- ``/healthz`` answers within 100 ms (p99) while 20 clients post 1.9 MB bodies.

No test bounds the planner's speed: the times bounded are the health endpoint's (the issue's
100 ms) and none other; the rest are counts, statuses and /proc facts.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from live_server import LiveServer, is_running, live_server, pool_workers, shipped_example

pytestmark = pytest.mark.system

PROBLEM = "application/problem+json"
#: The workers' address-space limit of the test server [MiB]: the default.
MEMORY_MB = 768


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A server with 2 workers, 4 queued requests, a 1 s grace and a lowered memory limit."""
    log = tmp_path_factory.mktemp("pool-faults") / "server.log"
    with live_server(log, HIIKA_WORKERS="2", HIIKA_QUEUE_LIMIT="4",
                     HIIKA_DEADLINE_GRACE_S="1", HIIKA_MAX_SAMPLES="1000000",
                     HIIKA_WORKER_MEMORY_MB=str(MEMORY_MB)) as s:  # fmt: skip
        yield s


def _slow_plan(base: str, **extra: Any) -> dict[str, Any]:
    """The helix sampled every 0.03 mm: about 0.9 s of planning (measured)."""
    return {**shipped_example(base, "helix"), "deadline_s": 30.0, "sample_period": 0.002,
            "interpolation": {"densify": True, "max_step_translation": 0.00003,
                              "max_step_rotation": 0.01}, **extra}  # fmt: skip


def _quick_plan(base: str) -> dict[str, Any]:
    return {**shipped_example(base, "square"), "deadline_s": 30.0}


def _readiness(base: str) -> dict[str, Any]:
    doc: dict[str, Any] = httpx.get(f"{base}/readyz", timeout=5).json()
    return doc


def _cpu_ticks(pid: int) -> int:
    """User plus system CPU time of a process [clock ticks], from /proc (Linux)."""
    stat = (Path("/proc") / str(pid) / "stat").read_text()
    fields = stat[stat.rindex(")") + 2 :].split()
    return int(fields[11]) + int(fields[12])  # utime, stime: fields 14 and 15 of stat


def _status_kib(pid: int, key: str) -> int:
    """A ``kB`` field of /proc/PID/status (``VmHWM``: peak resident memory)."""
    for line in (Path("/proc") / str(pid) / "status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise AssertionError(f"no {key} for {pid}")


def _busy(pids: list[int], idle: dict[int, int], n: int, alive: threading.Thread) -> list[int]:
    """Wait until ``n`` of ``pids`` have used 20 ticks (200 ms at 100 Hz) of CPU: planning,
    not the parse of a request (a plan is two jobs, which may run on different workers)."""
    while True:
        busy = [p for p in pids if _cpu_ticks(p) - idle[p] >= 20]
        if len(busy) >= n:
            return busy
        assert alive.is_alive(), "the work finished before its workers were seen busy"
        time.sleep(0.005)


def _wait(condition: Any, what: str, timeout: float = 60.0) -> None:
    """Wait for an event (a hang guard, not a speed limit)."""
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


def _ready_with_two(server: LiveServer) -> list[int]:
    server.wait_ready(timeout=60)
    _wait(lambda: len(pool_workers(server.proc.pid)) == 2, "two workers")
    return pool_workers(server.proc.pid)


def _post_all(base: str, docs: list[dict[str, Any]]
              ) -> tuple[list[threading.Thread], list[httpx.Response | None]]:  # fmt: skip
    out: list[httpx.Response | None] = [None] * len(docs)

    def send(i: int) -> None:
        out[i] = httpx.post(f"{base}/v1/plan", json=docs[i], timeout=120)

    threads = [threading.Thread(target=send, args=(i,)) for i in range(len(docs))]
    for t in threads:
        t.start()
    return threads, out


def test_a_killed_worker_costs_only_its_own_request(server: LiveServer) -> None:
    old = _ready_with_two(server)
    idle = {p: _cpu_ticks(p) for p in old}
    # Two slow plans, one per worker; once both run, two quick ones that wait in the queue.
    threads, out = _post_all(server.base, [_slow_plan(server.base), _slow_plan(server.base)])
    victim = _busy(old, idle, 2, threads[0])[0]
    queued, out_queued = _post_all(server.base, [_quick_plan(server.base)] * 2)
    _wait(lambda: _readiness(server.base)["in_flight"] == 4, "the quick plans to be queued")
    os.kill(victim, signal.SIGKILL)
    for t in threads + queued:
        t.join()  # httpx's timeout (120 s) is the guard against a hang
    statuses = [r.status_code if r is not None else None for r in out + out_queued]
    # The plan on the killed worker failed; the other worker's plan and the queued ones did not.
    assert sorted(statuses[:2]) == [200, 503], statuses  # type: ignore[type-var]
    assert statuses[2:] == [200, 200], statuses
    failed = next(r for r in out if r is not None and r.status_code == 503)
    assert failed.headers["content-type"].startswith(PROBLEM)
    assert failed.json()["errors"][0]["type"] == "worker_died"
    assert int(failed.headers["retry-after"]) >= 1
    # The dead worker alone is replaced: the survivor keeps its pid.
    _wait(lambda: _readiness(server.base).get("workers_alive") == 2, "a replacement worker")
    server.wait_ready(timeout=60)
    new = pool_workers(server.proc.pid)
    assert victim not in new and not is_running(victim)
    assert set(old) - {victim} <= set(new), (old, new)
    ready = _readiness(server.base)
    assert (ready["workers_alive"], ready["workers_warm"], ready["in_flight"]) == (2, 2, 0)


def test_an_overrun_is_504_and_its_worker_is_replaced(server: LiveServer) -> None:
    old = _ready_with_two(server)
    idle = {p: _cpu_ticks(p) for p in old}
    threads, out = _post_all(server.base, [_slow_plan(server.base, deadline_s=2.0)])
    (stuck,) = _busy(old, idle, 1, threads[0])[:1]
    # A stopped process runs no deadline check: only the pool's last resort can end the job.
    os.kill(stuck, signal.SIGSTOP)
    try:
        threads[0].join()
        resp = out[0]
        assert resp is not None and resp.status_code == 504, resp and resp.text[:300]
        assert resp.headers["content-type"].startswith(PROBLEM)
        assert [e["loc"] for e in resp.json()["errors"]] == [["body", "deadline_s"]]
        # The slot is released before the 504 is sent: the first look after it sees 0.
        assert _readiness(server.base)["in_flight"] == 0
        _wait(lambda: not is_running(stuck), "the overrunning worker to be terminated")
    finally:
        if is_running(stuck):
            os.kill(stuck, signal.SIGCONT)
    _wait(lambda: len(pool_workers(server.proc.pid)) == 2, "a replacement worker")
    server.wait_ready(timeout=60)
    assert stuck not in pool_workers(server.proc.pid)
    resp = httpx.post(f"{server.base}/v1/plan", json=_quick_plan(server.base), timeout=60)
    assert resp.status_code == 200, resp.text[:300]


def test_a_job_beyond_the_memory_limit_is_a_4xx_and_the_replica_serves(
    server: LiveServer,
) -> None:
    """Two waypoints of the square crawled at 0.02 % of the arm's limits, sampled at 1 kHz:
    more than the 768 MiB limit (measured: 800 MiB reached after 2.3 s, from a warm worker's
    533 MiB; the peak resident memory was 512 MiB). Either the service's
    cost check refuses it (422 naming a field) or the worker runs out of its address space
    (422 out_of_memory); never a 500, never a dead worker."""
    old = _ready_with_two(server)
    square = shipped_example(server.base, "square")
    doc = {**square, "waypoints": square["waypoints"][:2], "sample_period": 0.001,
           "deadline_s": 30.0, "limits": {"velocity_scale": 2e-4, "acceleration_scale": 2e-4,
                                          "jerk_scale": 2e-4}}  # fmt: skip
    resp = httpx.post(f"{server.base}/v1/plan", json=doc, timeout=120)
    assert resp.status_code in (422, 503), resp.text[:300]
    assert resp.headers["content-type"].startswith(PROBLEM)
    body = resp.json()
    assert "Traceback" not in resp.text
    if body["errors"][0]["type"] == "out_of_memory":
        assert f"({MEMORY_MB} MB)" in body["detail"]
    # The workers' peak resident memory stays under their address-space limit.
    for pid in pool_workers(server.proc.pid):
        assert _status_kib(pid, "VmHWM") < MEMORY_MB * 1024
    ok = httpx.post(f"{server.base}/v1/plan", json=_quick_plan(server.base), timeout=60)
    assert ok.status_code == 200, ok.text[:300]
    if resp.status_code == 422:  # the worker survived its MemoryError (or never had one)
        assert set(pool_workers(server.proc.pid)) == set(old)
    assert _readiness(server.base)["workers_alive"] == 2


#: The flood, run in its own process so that its 20 threads do not hold the GIL the probe needs
#: (in one process, the probe's own wait for the GIL would be measured as server latency).
#: A 1.9 MB body of 29,000 joint vectors is valid JSON over the 10,000 vectors accepted: a
#: worker parses and validates it (the work that ran on the event loop before) and refuses it.
_FLOOD = """
import json, sys, threading, time
import httpx
import numpy as np
base, seconds = sys.argv[1], float(sys.argv[2])
rng = np.random.default_rng(12)
body = json.dumps({"positions": rng.uniform(-1, 1, (29_000, 6)).round(6).tolist()}).encode()
assert 1_800_000 < len(body) < 2_000_000, len(body)
statuses = []
end = time.monotonic() + seconds
def flood():
    with httpx.Client(timeout=60) as c:
        while time.monotonic() < end:
            r = c.post(base + "/v1/fk", content=body, headers={"content-type": "application/json"})
            statuses.append(r.status_code)
threads = [threading.Thread(target=flood) for _ in range(20)]
for t in threads:
    t.start()
for t in threads:
    t.join()
sys.stdout.write(json.dumps(statuses))
"""


def test_healthz_answers_while_20_clients_post_large_bodies(server: LiveServer) -> None:
    """20 clients post 1.9 MB FK bodies (29,000 joint vectors, over the 10,000 accepted) for
    a few seconds; the health probe's p99 stays under 100 ms. Every flood request is a 422
    (parsed and refused in a worker) or a 503 at once (no slot free); none is a 500."""
    _ready_with_two(server)
    # The flood runs at the lowest CPU priority: on a small machine the load generator would
    # otherwise take the CPUs from the server it measures (measured on 2 cores: p99 0.14-0.21 s
    # with the flood at the server's priority, 0.02-0.04 s below it); in service, clients are
    # not on the replica's CPUs.
    flood = subprocess.Popen(["nice", "-n", "19", sys.executable, "-c", _FLOOD, server.base, "7"],
                             stdout=subprocess.PIPE, text=True)  # fmt: skip
    latencies = []
    with httpx.Client(timeout=10) as probe:
        time.sleep(1.0)  # the flood is under way
        end = time.monotonic() + 5.0
        while time.monotonic() < end:
            t0 = time.perf_counter()
            assert probe.get(f"{server.base}/healthz").status_code == 200
            latencies.append(time.perf_counter() - t0)
            time.sleep(0.02)
    out, _ = flood.communicate(timeout=120)
    assert flood.returncode == 0
    statuses = json.loads(out)
    assert len(latencies) > 50
    assert set(statuses) <= {422, 503} and 422 in statuses, sorted(set(statuses))
    assert float(np.percentile(latencies, 99)) < 0.100, np.percentile(latencies, [50, 99])


# ------------------------------------------------------------------------------ cold start
def _vm_size_mib(pid: int) -> float:
    for line in (Path("/proc") / str(pid) / "status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"no VmSize for pid {pid}")


def test_a_cold_start_leaves_the_workers_their_memory(tmp_path: Path) -> None:
    """With an empty kernel cache (a fresh checkout), the kernels are compiled before the
    workers start, not in them: a worker that compiles keeps LLVM's address space, most of its
    768 MiB limit, and would answer every plan "out of memory" while /readyz says ready."""
    log = tmp_path / "server.log"
    cache = tmp_path / "numba-cache"
    with live_server(log, wait=False, HIIKA_WORKERS="1", HIIKA_WORKER_MEMORY_MB=str(MEMORY_MB),
                     NUMBA_CACHE_DIR=str(cache)) as s:  # fmt: skip
        # While the kernels compile (some 25 s), a request is refused at once, 503 with
        # Retry-After: queued, it would wait for the warm-up and could pass its deadline there.
        s.wait_ready(60.0, path="/healthz")
        early = httpx.post(f"{s.base}/v1/fk", json={"positions": [[0.0] * 6]}, timeout=30)
        assert early.status_code == 503, early.text
        assert early.headers["retry-after"] and early.json()["errors"][0]["loc"] == ["server"]
        s.wait_ready()
        assert any(cache.rglob("*.nbi")), "the cache was not filled"
        (pid,) = pool_workers(s.proc.pid)
        used = _vm_size_mib(pid)
        r = httpx.post(f"{s.base}/v1/plan", json=_quick_plan(s.base), timeout=60)
        assert r.status_code == 200, r.text
        assert used < 0.8 * MEMORY_MB, f"a warm worker maps {used:.0f} MiB of {MEMORY_MB}"
    assert "near its limit" not in log.read_text()
