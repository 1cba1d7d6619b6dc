"""HTTP benchmark of POST /v1/plan: the real server on loopback against in-process planning.

Starts ``python -m api`` on a free 127.0.0.1 port, plans the paper's square
(``examples/square.json``; the short two-waypoint example when it is absent) at 1, 4 and 8
concurrent clients for a bounded number of requests each, and prints latency p50/p95/p99,
throughput and errors beside the in-process planning time, so that the HTTP overhead shows as a
ratio. Asserts nothing about time. Run: ``.venv/bin/python benchmarks/bench_api.py``.

The load generator shares the machine with the server, so it is kept lean: ``http.client``
with one keep-alive connection per client thread, the request body encoded once, the response
read as bytes (its status checked, not parsed). Besides wall times it prints CPU time per
request (``/proc``: user + system) of the client (this process), of the server's event-loop
process and of its planning workers, so that a noisy shared machine can be told apart from a
slow server.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import platform
import statistics
import sys
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from machine import cpu_name as _cpu  # noqa: E402
from machine import versions  # noqa: E402
from server import running_server  # noqa: E402

from api.examples import TWO_POINTS, square  # noqa: E402

HOST = "127.0.0.1"  # loopback only, by design
_TICK = os.sysconf("SC_CLK_TCK")


def _versions() -> str:
    return versions(("fastapi", "pydantic", "uvicorn", "orjson", "numpy", "toppra", "ruckig"))


def _cpu_s(pid: int) -> float:
    """User + system CPU time of one process [s] (0 when it is gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return 0.0
    fields = stat[stat.rindex(")") + 2 :].split()
    return (int(fields[11]) + int(fields[12])) / _TICK


def _children(pid: int) -> list[int]:
    """Direct child processes of pid (the pool's workers of the server)."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def cpu_snapshot(server_pid: int) -> dict[str, float]:
    """CPU seconds so far of this process (the client), the server and its workers."""
    return {
        "client": time.process_time(),
        "server": _cpu_s(server_pid),
        "workers": sum(_cpu_s(c) for c in _children(server_pid)),
    }


def in_process_ms(doc: dict, repeats: int) -> tuple[list[float], list[float]]:
    """Wall and CPU time of parse_request + plan + trajectory_document in this process [ms]."""
    from planner import parse_request, plan, trajectory_document

    body = {k: v for k, v in doc.items() if k not in ("layout", "deadline_s")}
    wall, cpu = [], []
    for _ in range(repeats + 1):
        t0, c0 = time.perf_counter(), time.process_time()
        args = parse_request(body)
        traj = plan(args.robot, args.waypoints, start=args.start, options=args.options,
                    limits=args.limits, process=args.process)  # fmt: skip
        trajectory_document(traj, doc.get("layout", "columns"))
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    return wall[1:], cpu[1:]  # the first run pays the imports


def run_level(base: str, body: bytes, clients: int, total: int, server_pid: int) -> dict:
    """Send ``total`` plans from ``clients`` threads (one keep-alive connection each)."""
    lat: list[float] = []
    errors: list[int] = []
    lock = threading.Lock()
    counter = iter(range(total))
    url = urlsplit(base)
    headers = {"content-type": "application/json", "content-length": str(len(body))}

    def client() -> None:
        conn = http.client.HTTPConnection(url.hostname, url.port, timeout=120)
        try:
            while True:
                with lock:
                    if next(counter, None) is None:
                        return
                t0 = time.perf_counter()
                try:
                    conn.request("POST", "/v1/plan", body=body, headers=headers)
                    resp = conn.getresponse()
                    resp.read()
                    status = resp.status
                except (OSError, http.client.HTTPException):
                    conn.close()  # reconnects on the next request
                    status = -1
                dt = (time.perf_counter() - t0) * 1e3
                with lock:
                    lat.append(dt)
                    if status != 200:
                        errors.append(status)
        finally:
            conn.close()

    threads = [threading.Thread(target=client) for _ in range(clients)]
    before = cpu_snapshot(server_pid)
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    after = cpu_snapshot(server_pid)
    a = np.array(lat)
    n = len(lat)
    cpu = {k: 1e3 * (after[k] - before[k]) / n for k in before}
    return {
        "clients": clients, "n": n, "errors": len(errors),
        "p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)),
        "p99": float(np.percentile(a, 99)), "rps": n / wall, "cpu": cpu,
        "busy": sum(after[k] - before[k] for k in before) / wall,
    }  # fmt: skip


def main() -> None:
    """Start the server, measure, print the table, stop the server."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=200, help="requests per concurrency level")
    ap.add_argument("--levels", default="1,4,8", help="concurrent clients, comma-separated")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()

    doc = square() or TWO_POINTS
    which = "square" if square() else "two-waypoint example (examples/square.json absent)"
    body = json.dumps(doc).encode()
    with running_server(HIIKA_WORKERS=str(args.workers), HIIKA_QUEUE_LIMIT="64") as (base, proc):
        first = httpx.post(f"{base}/v1/plan", json=doc, timeout=120)
        if first.status_code != 200:
            raise SystemExit(f"plan failed: {first.status_code} {first.text[:500]}")
        n_samples = len(first.json()["time_from_start"])
        n_bytes = len(first.content)
        # Warm every worker's caches: concurrent requests, so that each process serves some.
        run_level(base, body, args.workers, 10 * args.workers, proc.pid)
        rows = [run_level(base, body, int(c), args.requests, proc.pid)
                for c in args.levels.split(",")]  # fmt: skip
    local, local_cpu = in_process_ms(doc, 30)
    med = statistics.median(local)

    print(f"CPU: {_cpu()} x {os.cpu_count()}; Python {platform.python_version()}; {_versions()}")
    print(f"request: {which}, {len(doc['waypoints'])} waypoints, {n_samples} samples out "
          f"({n_bytes / 1e3:.0f} kB); server workers: {args.workers}")  # fmt: skip
    print(f"in-process plan: median {med:.1f} ms, p95 {np.percentile(local, 95):.1f} ms wall; "
          f"median {statistics.median(local_cpu):.1f} ms CPU (n=30)")  # fmt: skip
    print()
    print("| clients | requests | errors | p50 ms | p95 ms | p99 ms | plans/s | p50 / in-process |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['clients']} | {r['n']} | {r['errors']} | {r['p50']:.1f} | {r['p95']:.1f} | "
              f"{r['p99']:.1f} | {r['rps']:.1f} | {r['p50'] / med:.2f} |")  # fmt: skip
    print()
    print("CPU per request [ms] (client = this load generator; busy = cores in use on average):")
    print()
    print("| clients | client | server (event loop) | workers | total | busy cores |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        c = r["cpu"]
        print(f"| {r['clients']} | {c['client']:.1f} | {c['server']:.1f} | {c['workers']:.1f} | "
              f"{sum(c.values()):.1f} | {r['busy']:.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
