"""HTTP benchmark of POST /v1/plan: the real server on loopback against in-process planning.

Starts ``python -m api`` on a free 127.0.0.1 port, plans the paper's square
(``examples/square.json``; the short two-waypoint example when it is absent) at 1, 4 and 8
concurrent clients for a bounded number of requests each, and prints latency p50/p95/p99,
throughput and errors beside the in-process planning time, so that the HTTP overhead shows as a
ratio. Asserts nothing about time. Run: ``.venv/bin/python benchmarks/bench_api.py``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from machine import cpu_name as _cpu  # noqa: E402
from machine import versions  # noqa: E402
from server import running_server  # noqa: E402

from api.examples import TWO_POINTS, square  # noqa: E402

HOST = "127.0.0.1"  # loopback only, by design




def _versions() -> str:
    return versions(("fastapi", "pydantic", "uvicorn", "httpx", "numpy", "toppra", "ruckig"))




def in_process_ms(doc: dict, repeats: int) -> list[float]:
    """Wall time of parse_request + plan + trajectory_to_dict in this process [ms]."""
    from planner import plan
    from planner.request import parse_request, trajectory_to_dict

    body = {k: v for k, v in doc.items() if k not in ("layout", "deadline_s")}
    times = []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        args = parse_request(body)
        traj = plan(args.robot, args.waypoints, start=args.start, options=args.options,
                    limits=args.limits)  # fmt: skip
        trajectory_to_dict(traj, doc.get("layout", "columns"))
        times.append((time.perf_counter() - t0) * 1e3)
    return times[1:]  # the first run pays the imports


def run_level(base: str, doc: dict, clients: int, total: int) -> dict:
    """Send ``total`` plans from ``clients`` threads (one keep-alive connection each)."""
    lat: list[float] = []
    errors: list[int] = []
    lock = threading.Lock()
    counter = iter(range(total))

    def client() -> None:
        with httpx.Client(base_url=base, timeout=120) as c:
            while True:
                with lock:
                    if next(counter, None) is None:
                        return
                t0 = time.perf_counter()
                r = c.post("/v1/plan", json=doc)
                dt = (time.perf_counter() - t0) * 1e3
                with lock:
                    lat.append(dt)
                    if r.status_code != 200:
                        errors.append(r.status_code)

    threads = [threading.Thread(target=client) for _ in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    a = np.array(lat)
    return {
        "clients": clients, "n": len(lat), "errors": len(errors),
        "p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)),
        "p99": float(np.percentile(a, 99)), "rps": len(lat) / wall,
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
    with running_server(HIIKA_WORKERS=str(args.workers), HIIKA_QUEUE_LIMIT="64") as (base, proc):
        first = httpx.post(f"{base}/v1/plan", json=doc, timeout=120)
        if first.status_code != 200:
            raise SystemExit(f"plan failed: {first.status_code} {first.text[:500]}")
        n_samples = len(first.json()["time_from_start"])
        for _ in range(10):  # warm every worker's caches
            httpx.post(f"{base}/v1/plan", json=doc, timeout=120)
        rows = [run_level(base, doc, int(c), args.requests) for c in args.levels.split(",")]
    local = in_process_ms(doc, 30)
    med = statistics.median(local)

    print(f"CPU: {_cpu()} x {os.cpu_count()}; Python {platform.python_version()}; {_versions()}")
    print(f"request: {which}, {len(doc['waypoints'])} waypoints, {n_samples} samples out; "
          f"server workers: {args.workers}")  # fmt: skip
    print(f"in-process plan: median {med:.1f} ms, p95 {np.percentile(local, 95):.1f} ms (n=30)")
    print()
    print("| clients | requests | errors | p50 ms | p95 ms | p99 ms | plans/s | p50 / in-process |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['clients']} | {r['n']} | {r['errors']} | {r['p50']:.1f} | {r['p95']:.1f} | "
              f"{r['p99']:.1f} | {r['rps']:.1f} | {r['p50'] / med:.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
