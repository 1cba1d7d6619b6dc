"""Bounded loopback load test of POST /v1/plan against the real server, started here.

Starts ``python -m api`` on a free 127.0.0.1 port (no other target is possible: the address is
fixed), then 8 clients (``--clients``) each send plan requests back to back, one keep-alive
connection each, for 60 s (``--duration``), while a probe reads ``/healthz`` twice a second.
Prints latency p50/p95/p99, throughput, errors by status (goal: none), the health probe's
latency under load, and the server's resident memory (the uvicorn process and its pool
workers, from /proc) after start, after warm-up and at the end (goal: no growth beyond noise).
Asserts nothing about time. Run: ``.venv/bin/python benchmarks/load_test.py [--duration 60]``.
"""

from __future__ import annotations

import argparse
import collections
import http.client
import json
import os
import platform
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

from api.examples import TWO_POINTS, example  # noqa: E402

HOST = "127.0.0.1"  # loopback only, by design: there is no flag to aim this elsewhere



def _rss_kib(pid: int) -> int:
    """Resident set size of one process [KiB], 0 when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat[stat.rindex(")") + 2 :].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def memory(pid: int) -> tuple[float, float, int]:
    """(server RSS [MiB], sum of its children's RSS [MiB], number of children)."""
    kids = _children(pid)
    return _rss_kib(pid) / 1024, sum(_rss_kib(k) for k in kids) / 1024, len(kids)



def _versions() -> str:
    return versions(("fastapi", "uvicorn", "pydantic", "httpx", "numpy", "toppra", "ruckig"))




def load(base: str, doc: dict, clients: int, duration: float, server_pid: int) -> dict:
    """Run the clients and the health probe for ``duration`` seconds; collect everything."""
    stop = time.monotonic() + duration
    lock = threading.Lock()
    latencies: list[float] = []
    statuses: collections.Counter[str] = collections.Counter()
    probes: list[float] = []
    mem_samples: list[tuple[float, float]] = []

    url = urlsplit(base)
    body = json.dumps(doc).encode()

    def client(i: int) -> None:
        # Lean on purpose (it shares the cores with the server): http.client, one keep-alive
        # connection, the body encoded once, the response read as bytes and not parsed.
        n = 0
        conn = http.client.HTTPConnection(url.hostname, url.port, timeout=120)
        try:
            while time.monotonic() < stop:
                n += 1
                headers = {"content-type": "application/json", "x-request-id": f"load-{i}-{n}"}
                t0 = time.perf_counter()
                try:
                    conn.request("POST", "/v1/plan", body=body, headers=headers)
                    resp = conn.getresponse()
                    resp.read()
                    key = str(resp.status)
                except (OSError, http.client.HTTPException) as err:
                    conn.close()  # reconnects on the next request
                    key = type(err).__name__
                dt = (time.perf_counter() - t0) * 1e3
                with lock:
                    latencies.append(dt)
                    statuses[key] += 1
        finally:
            conn.close()

    def probe() -> None:
        with httpx.Client(base_url=base, timeout=30) as c:
            while time.monotonic() < stop:
                t0 = time.perf_counter()
                c.get("/healthz")
                probes.append((time.perf_counter() - t0) * 1e3)
                server, workers, _ = memory(server_pid)
                mem_samples.append((server, workers))
                time.sleep(0.5)

    threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
    threads.append(threading.Thread(target=probe))
    t0, c0 = time.perf_counter(), time.process_time()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    client_cpu = time.process_time() - c0
    return {
        "client_cpu": client_cpu,
        "latencies": np.array(latencies),
        "statuses": statuses,
        "wall": wall,
        "probes": np.array(probes),
        "mem": mem_samples,
    }


def main() -> None:
    """Start the server, warm it, load it, print the report, stop it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of load (default 60)")
    ap.add_argument("--clients", type=int, default=8, help="concurrent clients (default 8)")
    ap.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="server pool processes (HIIKA_WORKERS; default: the CPU count)",
    )
    ap.add_argument("--example", default="square", help="shipped example to plan (square)")
    args = ap.parse_args()
    if not 0 < args.duration <= 3600 or not 0 < args.clients <= 64:
        raise SystemExit("--duration must be in (0, 3600] s and --clients in 1..64")

    doc = example(args.example) or TWO_POINTS
    queue = str(max(16, 2 * args.clients))
    with running_server(HIIKA_WORKERS=str(args.workers), HIIKA_QUEUE_LIMIT=queue) as (base, proc):
        mem_start = memory(proc.pid)
        first = httpx.post(f"{base}/v1/plan", json=doc, timeout=120)
        if first.status_code != 200:
            raise SystemExit(f"plan failed: {first.status_code} {first.text[:500]}")
        n_samples = len(first.json()["time_from_start"])
        for _ in range(4 * args.workers):  # every worker plans a few times: caches are warm
            httpx.post(f"{base}/v1/plan", json=doc, timeout=120)
        mem_warm = memory(proc.pid)
        result = load(base, doc, args.clients, args.duration, proc.pid)
        mem_end = memory(proc.pid)

    lat, probes = result["latencies"], result["probes"]
    ok = result["statuses"].get("200", 0)
    errors = {k: v for k, v in result["statuses"].items() if k != "200"}
    mem = np.array(result["mem"]) if result["mem"] else np.zeros((1, 2))
    print(f"CPU: {_cpu()} x {os.cpu_count()}; Python {platform.python_version()}; {_versions()}")
    print(
        f"request: {args.example if example(args.example) else 'two-waypoint example'}, "
        f"{len(doc['waypoints'])} waypoints, {n_samples} samples out; server workers: "
        f"{args.workers}; clients: {args.clients}; duration: {args.duration:.0f} s"
    )
    print()
    print("| requests | ok | errors | p50 ms | p95 ms | p99 ms | max ms | plans/s |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    print(
        f"| {lat.size} | {ok} | {sum(errors.values())} {errors or ''} | "
        f"{np.percentile(lat, 50):.1f} | {np.percentile(lat, 95):.1f} | "
        f"{np.percentile(lat, 99):.1f} | {lat.max():.1f} | {ok / result['wall']:.1f} |"
    )
    print()
    print(f"load generator CPU: {1e3 * result['client_cpu'] / max(lat.size, 1):.2f} ms per request "
          f"(this process, the health probe included)")  # fmt: skip
    print()
    print(
        f"/healthz under load: n={probes.size}, p50 {np.percentile(probes, 50):.1f} ms, "
        f"p99 {np.percentile(probes, 99):.1f} ms, max {probes.max():.1f} ms"
    )
    print()
    print("| memory (RSS, MiB) | server process | children (sum) | processes |")
    print("|---|---:|---:|---:|")
    for label, (s, w, n) in (
        ("after start", mem_start),
        ("after warm-up", mem_warm),
        ("end of load", mem_end),
    ):
        print(f"| {label} | {s:.1f} | {w:.1f} | 1 + {n} |")
    print(
        f"| during load (min-max) | {mem[:, 0].min():.1f}-{mem[:, 0].max():.1f} | "
        f"{mem[:, 1].min():.1f}-{mem[:, 1].max():.1f} | |"
    )
    print(
        f"growth from warm-up to end: server {mem_end[0] - mem_warm[0]:+.1f} MiB, "
        f"workers {mem_end[1] - mem_warm[1]:+.1f} MiB"
    )


if __name__ == "__main__":
    main()
