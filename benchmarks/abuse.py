"""Issue 12's attacks against the real server on loopback, with a health probe and well-behaved
clients running alongside each one.

Starts ``python -m api`` on a free 127.0.0.1 port (no other target is possible: the address is
fixed) with 2 workers, a 2 s request-head timeout (``HIIKA_HEADER_TIMEOUT_S``) and a 2 s
default deadline (``HIIKA_DEFAULT_DEADLINE_S``: ``/v1/ik`` and ``/v1/fk`` take no
``deadline_s`` of their own), waits for ``/readyz``, then runs the attacks one at a time, each
for a few seconds (``--seconds``), while

- a probe process reads ``/healthz`` every 20 ms, and
- a client process with 2 threads plans the first 5 waypoints of ``examples/square.json``
  back to back (``deadline_s`` 10), one keep-alive connection each, as a well-behaved client
  would.

For each attack it prints the attack's answers (status x count, then the median / max time to
the answer), the pool workers' resident memory before the attack and its peak during it
(``VmHWM`` of /proc/PID/status, reset through /proc/PID/clear_refs before each attack, so that
the peak is the attack's own), the probe's p50 / p99, and the well-behaved requests sent and
failed (any answer but 200, or no answer; goal: 0), and how long after the attack the server
was ready again (both workers warm, nothing in flight; it waits for that before the next one).

The attackers' threads run at the lowest CPU priority (nice 19, set per thread): on a 2-core
machine they would otherwise take the CPUs from the server they measure (in service, clients
are not on the replica's CPUs); the probe and the well-behaved clients keep the normal priority.
The attackers' times include their own scheduling delay. Asserts nothing about time.
Run: ``.venv/bin/python benchmarks/abuse.py`` (about a minute on 2 cores).
"""

from __future__ import annotations

import argparse
import collections
import functools
import http.client
import json
import multiprocessing
import os
import platform
import selectors
import signal
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "system"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from live_server import HOST, live_server, pool_workers  # noqa: E402
from machine import cpu_name, versions  # noqa: E402

JSON = {"content-type": "application/json"}
#: The server's settings for the run (the rest are the defaults: queue 16, grace 1 s, 768 MiB).
SERVER_ENV = {"HIIKA_WORKERS": "2", "HIIKA_HEADER_TIMEOUT_S": "2",
              "HIIKA_DEFAULT_DEADLINE_S": "2", "HIIKA_LOG_LEVEL": "warning"}  # fmt: skip
PROBE_PERIOD_S = 0.02
WELL_BEHAVED_CLIENTS = 2
#: Longest wait for the server to settle between attacks (both workers warm, none in flight).
SETTLE_S = 90.0


def _example(name: str) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads((ROOT / "examples" / f"{name}.json").read_text())
    return doc


def _lowest_priority() -> None:
    """Nice 19 for the calling thread only (Linux: a thread id is a PRIO_PROCESS target)."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except OSError:
        pass


def _post(conn: http.client.HTTPConnection, path: str, body: bytes) -> str:
    """POST ``body`` on ``conn``; the status as text, or the exception's name (then reconnect)."""
    try:
        conn.request("POST", path, body=body, headers=JSON)
        resp = conn.getresponse()
        resp.read()
        return str(resp.status)
    except (OSError, http.client.HTTPException) as err:
        conn.close()
        return type(err).__name__


# ------------------------------------------------------------------------------- the observers
def _probe_main(port: int, ctl: Connection) -> None:
    """Child process: on each "go", GET /healthz every 20 ms until the next message; send back
    (latencies [s], failures)."""
    while ctl.recv() == "go":
        conn = http.client.HTTPConnection(HOST, port, timeout=30)
        latencies, failures = [], 0
        next_at = time.perf_counter()
        while not ctl.poll():
            t0 = time.perf_counter()
            try:
                conn.request("GET", "/healthz")
                resp = conn.getresponse()
                resp.read()
                failures += resp.status != 200
            except (OSError, http.client.HTTPException):
                conn.close()
                failures += 1
            latencies.append(time.perf_counter() - t0)
            next_at = max(next_at + PROBE_PERIOD_S, time.perf_counter())
            time.sleep(max(0.0, next_at - time.perf_counter()))
        conn.close()
        ctl.recv()  # "stop"
        ctl.send((latencies, failures))


def _well_behaved(port: int, body: bytes, stop: threading.Event, statuses: list[str]) -> None:
    conn = http.client.HTTPConnection(HOST, port, timeout=60)
    while not stop.is_set():
        statuses.append(_post(conn, "/v1/plan", body))
    conn.close()


def _clients_main(port: int, body: bytes, ctl: Connection) -> None:
    """Child process: on each "go", 2 threads plan ``body`` back to back until the next
    message; send back the statuses of every request."""
    while ctl.recv() == "go":
        stop = threading.Event()
        statuses: list[str] = []
        threads = [threading.Thread(target=_well_behaved, args=(port, body, stop, statuses))
                   for _ in range(WELL_BEHAVED_CLIENTS)]  # fmt: skip
        for t in threads:
            t.start()
        ctl.recv()  # "stop"
        stop.set()
        for t in threads:
            t.join()
        ctl.send(statuses)


class Observer:
    """A child process that measures while an attack runs (:meth:`start`, :meth:`stop`)."""

    def __init__(self, target: Callable[..., None], *args: Any) -> None:
        """Start the process (spawn: nothing of this process's threads is copied)."""
        ctx = multiprocessing.get_context("spawn")
        self.ctl, child = ctx.Pipe()
        self.proc = ctx.Process(target=target, args=(*args, child), daemon=True)
        self.proc.start()

    def start(self) -> None:
        """Begin measuring."""
        self.ctl.send("go")

    def stop(self) -> Any:
        """Stop measuring and return what was measured."""
        self.ctl.send("stop")
        return self.ctl.recv()

    def close(self) -> None:
        """End the process."""
        self.ctl.send("exit")
        self.proc.join(timeout=10)


# ------------------------------------------------------------------------- the server's memory
def _status_field(pid: int, key: str) -> int:
    """A number of /proc/PID/status (``VmHWM`` [KiB], ...), 0 when the process is gone."""
    try:
        for line in (Path("/proc") / str(pid) / "status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def _reset_peaks(pids: list[int]) -> bool:
    """Reset each process's VmHWM to its current RSS (``clear_refs`` 5); False if refused."""
    ok = True
    for pid in pids:
        try:
            (Path("/proc") / str(pid) / "clear_refs").write_text("5")
        except OSError:
            ok = False
    return ok


class PeakSampler:
    """Samples the pool workers' VmHWM every 50 ms in a thread (a worker replaced during the
    attack is counted up to its last sample)."""

    def __init__(self, server_pid: int) -> None:
        """Start sampling."""
        self.server_pid, self.peak_kib = server_pid, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _sample(self) -> None:
        for pid in pool_workers(self.server_pid):
            self.peak_kib = max(self.peak_kib, _status_field(pid, "VmHWM"))

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            self._sample()

    def stop(self) -> int:
        """Stop; the peak seen [KiB]."""
        self._stop.set()
        self._thread.join()
        self._sample()
        return self.peak_kib


# ---------------------------------------------------------------------------------- the attacks
@dataclass
class Ctx:
    """What an attack needs: the server and the run's window."""

    base: str
    port: int
    server_pid: int
    seconds: float
    notes: list[str] = field(default_factory=list)


Answers = list[tuple[str, float]]


def _loop(ctx: Ctx, path: str, body: bytes, threads: int) -> Answers:
    """``threads`` clients post ``body`` back to back for ``ctx.seconds``."""
    out: Answers = []
    end = time.monotonic() + ctx.seconds

    def client() -> None:
        _lowest_priority()
        conn = http.client.HTTPConnection(HOST, ctx.port, timeout=120)
        while time.monotonic() < end:
            t0 = time.perf_counter()
            status = _post(conn, path, body)
            out.append((status, time.perf_counter() - t0))
        conn.close()

    _run_threads([client] * threads)
    return out


def _at_once(ctx: Ctx, path: str, bodies: list[bytes]) -> Answers:
    """One client per body, all started together, one request each."""
    out: Answers = []
    barrier = threading.Barrier(len(bodies))

    def client(body: bytes) -> None:
        _lowest_priority()
        conn = http.client.HTTPConnection(HOST, ctx.port, timeout=120)
        conn.connect()
        barrier.wait()
        t0 = time.perf_counter()
        status = _post(conn, path, body)
        out.append((status, time.perf_counter() - t0))
        conn.close()

    _run_threads([functools.partial(client, b) for b in bodies])
    return out


def _run_threads(targets: list[Callable[[], None]]) -> None:
    threads = [threading.Thread(target=t, daemon=True) for t in targets]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def _square(n: int | None = None, **extra: Any) -> bytes:
    doc = _example("square")
    if n is not None:
        doc["waypoints"] = doc["waypoints"][:n]
    return json.dumps({**doc, **extra}).encode()


def _slow_plan(step: float, deadline_s: float) -> bytes:
    """The helix sampled every ``step`` [m] (about 1 s of planning at 3e-5 m)."""
    doc = {**_example("helix"), "deadline_s": deadline_s, "sample_period": 0.002,
           "interpolation": {"densify": True, "max_step_translation": step,
                             "max_step_rotation": 0.01}}  # fmt: skip
    return json.dumps(doc).encode()


def baseline(ctx: Ctx) -> Answers:
    """No attack: the probe and the well-behaved clients alone."""
    time.sleep(ctx.seconds)
    return []


def velocity_scale(ctx: Ctx) -> Answers:
    """The square's first 10 waypoints at ``velocity_scale`` 1e-4 (was 8.4 s and 5.2 GB)."""
    return _loop(ctx, "/v1/plan", _square(10, limits={"velocity_scale": 1e-4}), 4)


def velocity_scale_budget(ctx: Ctx) -> Answers:
    """``velocity_scale`` 1e-3 (the schema's floor) on the square's first 10 waypoints: a plan of
    minutes, refused by the budget after TOPP-RA, before the jerk stage's check grid."""
    return _loop(ctx, "/v1/plan", _square(10, limits={"velocity_scale": 1e-3}), 4)


def step_floor(ctx: Ctx) -> Answers:
    """``max_step_translation`` at its floor (1e-5 m) on a 120-waypoint back-and-forth path."""
    doc = _example("square")
    wps = doc["waypoints"][:10]
    body = {**doc, "waypoints": [wps[0], wps[5]] * 60,
            "interpolation": {"max_step_translation": 1e-5}}  # fmt: skip
    return _loop(ctx, "/v1/plan", json.dumps(body).encode(), 4)


def velocity_override(ctx: Ctx) -> Answers:
    """A joint velocity override of 1e-20 rad/s (was a 500)."""
    return _loop(ctx, "/v1/plan", _square(10, limits={"velocity": [1e-20] * 6}), 4)


def acceleration_override(ctx: Ctx) -> Answers:
    """A joint acceleration override of 1e308 rad/s^2 (was a 500)."""
    return _loop(ctx, "/v1/plan", _square(10, limits={"acceleration": [1e308] * 6}), 4)


def ik_paper(ctx: Ctx) -> Answers:
    """4 clients at once: ``/v1/ik`` with 1,000 poses, ``method`` paper (about 22 ms a pose),
    under the 2 s default deadline (was a 504 at 11 s and a worker busy for 35 s)."""
    sq = _example("square")
    poses = [{"position": w["position"], "orientation": w["orientation"]}
             for w in sq["waypoints"]] * 10  # fmt: skip
    body = json.dumps({"robot": sq["robot"], "poses": poses[:1000], "method": "paper"}).encode()
    return _at_once(ctx, "/v1/ik", [body] * 4)


def slow_deadline(ctx: Ctx) -> Answers:
    """2 clients post the helix sampled every 0.02 mm with ``deadline_s`` 0.5, back to back."""
    return _loop(ctx, "/v1/plan", _slow_plan(2e-5, 0.5), 2)


def large_bodies(ctx: Ctx) -> Answers:
    """20 clients post 1.9 MB FK bodies (29,000 joint vectors, 10,000 allowed)."""
    rng = np.random.default_rng(12)
    body = json.dumps({"positions": rng.uniform(-1, 1, (29_000, 6)).round(6).tolist()}).encode()
    ctx.notes.append(f"large bodies: {len(body) / 1e6:.2f} MB each")
    return _loop(ctx, "/v1/fk", body, 20)


def slow_flood(ctx: Ctx) -> Answers:
    """30 clients at once post the helix at 0.03 mm (about 1 s each) with ``deadline_s`` 3:
    18 admission slots (2 workers + 16 queued), so 12 or more 503s at once."""
    return _at_once(ctx, "/v1/plan", [_slow_plan(3e-5, 3.0)] * 30)


def seed(ctx: Ctx) -> Answers:
    """``/v1/ik`` with waypoint 0 of the square and a seed of 1e308 on joint 4."""
    sq = _example("square")
    w = sq["waypoints"][0]
    body = {"robot": sq["robot"], "poses": [{"position": w["position"],
                                             "orientation": w["orientation"]}],
            "seed": [1.5, 1.5, 1.5, 1e308, -1.5, -1.5]}  # fmt: skip
    return _loop(ctx, "/v1/ik", json.dumps(body).encode(), 4)


def slow_heads(ctx: Ctx) -> Answers:
    """50 connections send a request head one byte per connection every 0.2 s, never whole;
    the time is until the server closed the connection, the status what it answered."""
    _lowest_priority()
    head = b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Pad: " + b"a" * 4000
    sel = selectors.DefaultSelector()
    opened: dict[socket.socket, float] = {}
    got: dict[socket.socket, bytes] = {}
    for _ in range(50):
        s = socket.create_connection((HOST, ctx.port))
        opened[s], got[s] = time.perf_counter(), b""
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ)
    out: Answers = []
    sent, next_drip, give_up = 0, time.monotonic(), time.monotonic() + 30
    while sel.get_map() and time.monotonic() < give_up:
        if time.monotonic() >= next_drip:
            for s in opened:
                if s in got:  # still open
                    try:
                        s.send(head[sent : sent + 1])
                    except OSError:
                        pass
            sent, next_drip = sent + 1, time.monotonic() + 0.2
        for key, _ in sel.select(timeout=0.02):
            sock = key.fileobj
            assert isinstance(sock, socket.socket)
            try:
                data = sock.recv(65536)
            except BlockingIOError:
                continue
            except ConnectionResetError:
                data = b""
            if data:
                got[sock] += data
                continue
            sel.unregister(sock)
            raw = got.pop(sock)
            status = raw.split(b" ", 2)[1].decode() if raw.startswith(b"HTTP/") else "closed"
            out.append((status, time.perf_counter() - opened[sock]))
    for s in opened:
        if s in got:
            out.append(("still open", time.perf_counter() - opened[s]))
        s.close()
    sel.close()
    return out


def kill_worker(ctx: Ctx) -> Answers:
    """A slow plan (the helix at 0.02 mm, about 1 s), then ``kill -9`` of the worker that
    runs it. The attack goes on for ``ctx.seconds`` after the killed request's answer, while
    the replacement worker warms up."""
    out: Answers = []
    body = _slow_plan(2e-5, 10.0)

    def slow() -> None:
        _lowest_priority()
        conn = http.client.HTTPConnection(HOST, ctx.port, timeout=120)
        t0 = time.perf_counter()
        status = _post(conn, "/v1/plan", body)
        out.append((status, time.perf_counter() - t0))

    thread = threading.Thread(target=slow, daemon=True)
    thread.start()
    time.sleep(0.3)  # parsed, and planning
    # A worker that finishes a job blocks reading the next one: a voluntary context switch.
    # The worker that made the fewest over 0.3 s ran one job all along: the slow plan.
    workers = pool_workers(ctx.server_pid)
    before = {p: _status_field(p, "voluntary_ctxt_switches") for p in workers}
    time.sleep(0.3)
    switches = {p: _status_field(p, "voluntary_ctxt_switches") - before[p] for p in workers}
    victim = min(switches, key=switches.__getitem__)
    if thread.is_alive():
        os.kill(victim, signal.SIGKILL)
        seen = ", ".join(f"{p} {n}" for p, n in sorted(switches.items()))
        ctx.notes.append(f"kill -9: worker {victim} (voluntary context switches over 0.3 s: "
                         f"{seen})")  # fmt: skip
    else:
        ctx.notes.append("kill -9: the slow plan finished before a worker was chosen")
    thread.join()
    time.sleep(ctx.seconds)
    return out


ATTACKS: dict[str, tuple[str, Callable[[Ctx], Answers]]] = {
    "baseline": ("none (baseline)", baseline),
    "velocity_scale": ("velocity_scale 1e-4, square[:10]", velocity_scale),
    "velocity_scale_budget": ("velocity_scale 1e-3, square[:10]", velocity_scale_budget),
    "step_floor": ("max_step_translation 1e-5, 120 wps", step_floor),
    "velocity_override": ("limits.velocity 1e-20", velocity_override),
    "acceleration_override": ("limits.acceleration 1e308", acceleration_override),
    "ik_paper": ("/v1/ik 1,000 poses paper, 2 s x4", ik_paper),
    "slow_deadline": ("helix 0.02 mm, deadline 0.5 s", slow_deadline),
    "large_bodies": ("20 clients x 1.9 MB bodies", large_bodies),
    "slow_flood": ("30 slow plans at once", slow_flood),
    "seed": ("/v1/ik seed 1e308", seed),
    "slow_heads": ("50 heads byte by byte", slow_heads),
    "kill_worker": ("kill -9 a worker during a plan", kill_worker),
}  # fmt: skip


# ------------------------------------------------------------------------------------- the run
def _settle(base: str, timeout: float) -> None:
    """Wait until both workers are warm and nothing is in flight."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            r = httpx.get(f"{base}/readyz", timeout=5)
            doc = r.json()
            if r.status_code == 200 and doc["in_flight"] == 0 and doc["workers_warm"] == 2:
                return
        except (httpx.TransportError, ValueError, KeyError):
            pass
        time.sleep(0.1)
    raise SystemExit(f"the server did not settle within {timeout:.0f} s")


@dataclass
class Row:
    """One attack's measurements."""

    name: str
    answers: Answers
    rss_before_kib: int
    rss_peak_kib: int
    probe: list[float]
    probe_failures: int
    well_behaved: list[str]
    settle_s: float


def _answers_text(answers: Answers) -> str:
    if not answers:
        return "-"
    by: dict[str, list[float]] = collections.defaultdict(list)
    for status, dt in answers:
        by[status].append(dt)
    return ", ".join(
        f"{s} x{len(t)} {np.median(t):.2f}/{max(t):.2f}" for s, t in sorted(by.items())
    )


def _well_behaved_text(statuses: list[str]) -> str:
    bad = collections.Counter(s for s in statuses if s != "200")
    lost = f" ({', '.join(f'{s} x{n}' for s, n in sorted(bad.items()))})" if bad else ""
    return f"{len(statuses)} / {sum(bad.values())}{lost}"


def run_attack(ctx: Ctx, name: str, probe: Observer, clients: Observer) -> Row:
    """Settle, reset the workers' peaks, run one attack under observation."""
    label, fn = ATTACKS[name]
    _settle(ctx.base, SETTLE_S)
    workers = pool_workers(ctx.server_pid)
    if not _reset_peaks(workers):
        ctx.notes.append("clear_refs refused: peaks are since each worker started")
    before = max(_status_field(p, "VmRSS") for p in workers)
    sampler = PeakSampler(ctx.server_pid)
    probe.start()
    clients.start()
    answers = fn(ctx)
    well_behaved = clients.stop()
    latencies, failures = probe.stop()
    t0 = time.monotonic()
    _settle(ctx.base, SETTLE_S)
    settle_s = time.monotonic() - t0
    peak = sampler.stop()
    return Row(label, answers, before, peak, latencies, failures, well_behaved, settle_s)


def table(rows: list[Row]) -> list[str]:
    """The fixed-width table of the rows."""
    head = ["attack", "answers: status xN median/max s", "worker RSS MiB",
            "/healthz p50/p99 ms", "well-behaved sent / failed", "ready again s"]  # fmt: skip
    cells = []
    for r in rows:
        p = np.array(r.probe) * 1e3
        health = f"{np.percentile(p, 50):.1f} / {np.percentile(p, 99):.1f}" if p.size else "-"
        if r.probe_failures:
            health += f" ({r.probe_failures} failed)"
        cells.append([r.name, _answers_text(r.answers),
                      f"{r.rss_before_kib / 1024:.0f} -> {r.rss_peak_kib / 1024:.0f}",
                      health, _well_behaved_text(r.well_behaved), f"{r.settle_s:.1f}"])  # fmt: skip
    widths = [max(len(x) for x in col) for col in zip(head, *cells, strict=True)]
    right = [False, False, True, True, True, True]

    def line(items: list[str]) -> str:
        padded = (x.rjust(w) if r else x.ljust(w)
                  for x, w, r in zip(items, widths, right, strict=True))  # fmt: skip
        return "| " + " | ".join(padded) + " |"

    rule = "|" + "|".join(("-" * (w + 1) + ":") if r else ("-" * (w + 2))
                          for w, r in zip(widths, right, strict=True)) + "|"  # fmt: skip
    return [line(head), rule, *(line(c) for c in cells)]


def main() -> None:
    """Start the server and the observers, run the attacks, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0,
                    help="length of each looping attack [s] (default 3)")  # fmt: skip
    ap.add_argument("--only", default="", help=f"comma-separated subset of: {', '.join(ATTACKS)}")
    args = ap.parse_args()
    names = [n for n in args.only.split(",") if n] or list(ATTACKS)
    unknown = set(names) - set(ATTACKS)
    if unknown or not 0.5 <= args.seconds <= 30:
        raise SystemExit(f"unknown attacks {sorted(unknown)} or --seconds outside [0.5, 30]")

    started = time.monotonic()
    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp, \
            live_server(Path(tmp) / "server.log", **SERVER_ENV) as server:  # fmt: skip
        port = int(server.base.rsplit(":", 1)[1])
        ctx = Ctx(server.base, port, server.proc.pid, args.seconds)
        probe = Observer(_probe_main, port)
        clients = Observer(_clients_main, port, _square(5, deadline_s=10.0))
        try:
            for _ in range(4):  # every worker has planned the small request: caches are warm
                httpx.post(f"{server.base}/v1/plan", content=_square(5, deadline_s=10.0),
                           headers=JSON, timeout=60)  # fmt: skip
            for name in names:
                rows.append(run_attack(ctx, name, probe, clients))
                print(f"  {name}: done at {time.monotonic() - started:.0f} s", file=sys.stderr)
        finally:
            probe.close()
            clients.close()
        log = (Path(tmp) / "server.log").read_text().splitlines()
    tracebacks = sum("Traceback" in line for line in log)

    print(f"command: {' '.join([Path(sys.executable).name, *sys.argv])}")
    print(f"CPU: {cpu_name()} x {os.cpu_count()}; Python {platform.python_version()}; "
          f"{versions(('uvicorn', 'fastapi', 'pebble', 'numpy'))}")  # fmt: skip
    print(f"server: {' '.join(f'{k}={v}' for k, v in SERVER_ENV.items())}; well-behaved: "
          f"{WELL_BEHAVED_CLIENTS} clients planning square[:5]; probe every "
          f"{PROBE_PERIOD_S * 1e3:.0f} ms; looping attacks {args.seconds:g} s; "
          f"run {time.monotonic() - started:.0f} s")  # fmt: skip
    print()
    for line in table(rows):
        print(line)
    print()
    for note in ctx.notes:
        print(f"note: {note}")
    print(f"note: server log: {len(log)} lines, {tracebacks} tracebacks")


if __name__ == "__main__":
    main()
