"""Start the real service (``python -m api``) on a free loopback port, for the system tests."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[2]
HOST = "127.0.0.1"


def free_port() -> int:
    """A TCP port free on the loopback interface right now."""
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


@dataclass
class LiveServer:
    """A running server: its base URL, process and log file."""

    base: str
    proc: subprocess.Popen
    log: Path

    def wait_ready(self, timeout: float = 120.0, path: str = "/readyz") -> None:
        """Poll ``path`` until it answers 200 (``/readyz``: the pool is warm; ``/healthz``: the
        process answers)."""
        end = time.monotonic() + timeout
        while True:
            assert self.proc.poll() is None, self.log.read_text()
            try:
                if httpx.get(f"{self.base}{path}", timeout=2).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            assert time.monotonic() < end, "server did not become ready"
            time.sleep(0.1)


@contextmanager
def live_server(log: Path, wait: bool = True, **env: str) -> Iterator[LiveServer]:
    """Run ``python -m api`` on 127.0.0.1 with ``HIIKA_*`` overrides until the block ends;
    with ``wait``, the block starts once ``/readyz`` answers 200."""
    port = free_port()
    full_env = {**os.environ, "HIIKA_LOG_JSON": "true", **env}
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "api", "--host", HOST, "--port", str(port)],
            cwd=ROOT, env=full_env, stdout=out, stderr=subprocess.STDOUT,
        )  # fmt: skip
    server = LiveServer(f"http://{HOST}:{port}", proc, log)
    try:
        if wait:
            server.wait_ready()
        yield server
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def children(pid: int) -> list[int]:
    """PIDs of the live child processes of ``pid``, read from /proc (Linux)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        # The command name (field 2) is in parentheses and may hold spaces: split after it.
        fields = stat[stat.rindex(")") + 2 :].split()
        state, ppid = fields[0], int(fields[1])
        if ppid == pid and state != "Z":
            out.append(int(entry.name))
    return sorted(out)


def cmdline(pid: int) -> str:
    """The command line of a process, or "" when it is gone."""
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def pool_workers(pid: int) -> list[int]:
    """The process pool's worker PIDs under the server ``pid`` (not the resource tracker)."""
    return [c for c in children(pid) if "spawn_main" in cmdline(c)]


def is_running(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie."""
    try:
        stat = (Path("/proc") / str(pid) / "stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def shipped_example(base: str, name: str) -> dict[str, Any]:
    """A request the server ships; a missing one fails the test (a broken package)."""
    resp = httpx.get(f"{base}/v1/examples/{name}", timeout=10)
    assert resp.status_code == 200, f"the server does not ship {name!r}: {resp.text}"
    doc: dict[str, Any] = resp.json()
    return doc
