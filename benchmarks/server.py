"""Run the real service on a free loopback port for a benchmark (no target but 127.0.0.1)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

HOST = "127.0.0.1"  # loopback only, by design
ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    """A TCP port free on the loopback interface right now."""
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


@contextmanager
def running_server(**env: str) -> Iterator[tuple[str, subprocess.Popen]]:
    """``python -m api`` with ``HIIKA_*`` overrides, ready, until the block ends: (base, proc).

    Raises:
        SystemExit: if the server is not ready within 120 s.
    """
    port = free_port()
    base = f"http://{HOST}:{port}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "api", "--host", HOST, "--port", str(port)], cwd=ROOT,
        env={**os.environ, "HIIKA_LOG_LEVEL": "warning", **env},
    )  # fmt: skip
    try:
        end = time.monotonic() + 120
        while True:
            try:
                if httpx.get(f"{base}/readyz", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > end or proc.poll() is not None:
                raise SystemExit("server did not become ready")
            time.sleep(0.2)
        yield base, proc
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
