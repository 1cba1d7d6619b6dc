"""The compose stack under podman, for ``tests/deploy/test_stack.py``: build, up, health, down.

Everything goes through the ``podman`` and ``podman-compose`` command lines, with podman's
configuration from ``tests/deploy/containers.conf`` (unless ``CONTAINERS_CONF`` names another).
The base images come from ``docker/local-images.sh`` (no registry needed).

Readiness is polled with ``podman healthcheck run``, which runs the image's own health command
(``/readyz`` on 127.0.0.1 inside the container): podman runs health checks on a timer only where
systemd is there to run it, and podman-compose ignores ``condition: service_healthy`` before
podman 4.6, so the test does the waiting itself.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docker" / "compose.yaml"
DOCKERFILE = ROOT / "docker" / "Dockerfile"
CONTAINERS_CONF = Path(__file__).resolve().parent / "containers.conf"
#: What docker/local-images.sh makes: the Python base passed to docker/Dockerfile.
PYTHON_IMAGE = os.environ.get("PYTHON_IMAGE", "localhost/hiika-python:bookworm")
#: compose.yaml's names: the planner's image and the nginx image.
PLANNER_IMAGE = "hiika-planner:latest"
NGINX_IMAGE = "docker.io/library/nginx:1.27-alpine"
#: Where nginx listens on the host (compose.yaml's HIIKA_PUBLISH): this host only.
PORT = int(os.environ.get("HIIKA_DEPLOY_PORT", "8080"))
PUBLISH = f"127.0.0.1:{PORT}"


def podman_compose() -> str | None:
    """The podman-compose command: next to this Python (the venv's) or on PATH."""
    here = Path(sys.executable).parent / "podman-compose"
    return str(here) if here.is_file() else shutil.which("podman-compose")


def environment() -> dict[str, str]:
    """The environment of every podman command: this directory's containers.conf, the host's
    address for nginx."""
    env = dict(os.environ)
    env.setdefault("CONTAINERS_CONF", str(CONTAINERS_CONF))
    env["HIIKA_PUBLISH"] = PUBLISH
    return env


def run(*args: str, check: bool = True, timeout: float = 600,
        stdin: str | None = None) -> subprocess.CompletedProcess[str]:  # fmt: skip
    """A command's completed process (text), raising with its output when it fails."""
    p = subprocess.run(list(args), env=environment(), capture_output=True, text=True,
                       timeout=timeout, input=stdin)  # fmt: skip
    if check and p.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} exited {p.returncode}:\n{p.stdout}\n{p.stderr}")
    return p


def build_image() -> float:
    """Build docker/Dockerfile as it is into compose's image name; returns the seconds taken."""
    t0 = time.monotonic()
    # --format docker: podman's default (OCI) image format has no HEALTHCHECK, and drops it.
    run("podman", "build", "--format", "docker", "--build-arg", f"PYTHON_IMAGE={PYTHON_IMAGE}",
        "--network", "host", "-f", str(DOCKERFILE), "-t", PLANNER_IMAGE, str(ROOT),
        timeout=1800)  # fmt: skip
    return time.monotonic() - t0


def started_at(name: str) -> float:
    """When a container last started, as a Unix time [s] (podman's clock is the host's)."""
    stamp = json.loads(run("podman", "inspect", name, "--format",
                           "{{json .State.StartedAt}}").stdout)  # fmt: skip
    # RFC 3339 with nanoseconds ("2026-01-02T03:04:05.123456789Z"): whole seconds, fraction, zone.
    m = re.fullmatch(r"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d)(\.\d+)?(Z|[+-]\d\d:\d\d)", stamp)
    if m is None:
        raise ValueError(f"unexpected StartedAt of {name}: {stamp!r}")
    zone = "+00:00" if m[3] == "Z" else m[3]
    return datetime.fromisoformat(m[1] + zone).timestamp() + float(m[2] or 0.0)


@dataclass
class Stack:
    """A compose project brought up from docker/compose.yaml, and its containers."""

    project: str
    planners: list[str] = field(default_factory=list)
    nginx: str = ""
    #: Per planner replica: seconds from its container's start to its first healthy check.
    ready_s: dict[str, float] = field(default_factory=dict)
    #: Per planner replica: the status of its first plan, and the seconds it took.
    first_plans: dict[str, tuple[str, float]] = field(default_factory=dict)

    def compose(self, *args: str, check: bool = True,
                timeout: float = 600) -> subprocess.CompletedProcess[str]:  # fmt: skip
        exe = podman_compose()
        assert exe is not None
        return run(exe, "-p", self.project, "-f", str(COMPOSE), *args, check=check,
                   timeout=timeout)  # fmt: skip

    def up(self) -> None:
        """compose up -d, then the containers by service (compose's labels)."""
        self.compose("up", "-d", "--no-build", timeout=900)
        self.planners = self.containers("planner")
        nginx = self.containers("nginx")
        self.nginx = nginx[0] if nginx else ""

    def containers(self, service: str) -> list[str]:
        """The names of a service's containers, sorted."""
        out = run("podman", "ps", "-a", "--format", "{{.Names}}",
                  "--filter", f"label=io.podman.compose.project={self.project}",
                  "--filter", f"label=io.podman.compose.service={service}").stdout  # fmt: skip
        return sorted(out.split())

    def down(self) -> None:
        """compose down, then anything of the project that is left (containers, network)."""
        self.compose("down", "-t", "5", check=False, timeout=300)
        left = run("podman", "ps", "-aq", "--filter",
                   f"label=io.podman.compose.project={self.project}", check=False).stdout.split()
        if left:
            run("podman", "rm", "-f", "-t", "0", *left, check=False)
        run("podman", "network", "rm", "-f", f"{self.project}_default", check=False)

    def healthy(self, name: str) -> bool:
        """Whether the container's own health command passes now."""
        return run("podman", "healthcheck", "run", name, check=False, timeout=60).returncode == 0

    def wait_healthy(self, names: list[str], timeout: float) -> dict[str, float]:
        """Poll each container's health until it passes; per container, the seconds from its
        start to the first pass (resolution: one poll round, about a second)."""
        ready: dict[str, float] = {}
        end = time.monotonic() + timeout
        while len(ready) < len(names) and time.monotonic() < end:
            for name in names:
                if name not in ready and self.healthy(name):
                    ready[name] = time.time() - started_at(name)
            time.sleep(0.5)
        missing = [n for n in names if n not in ready]
        if missing:
            logs = {n: run("podman", "logs", "--tail", "20", n, check=False).stderr[-2000:]
                    for n in missing}  # fmt: skip
            raise TimeoutError(f"not healthy after {timeout} s: {missing}; logs: {logs}")
        return ready

    def logs(self, name: str) -> str:
        """A container's output so far (stdout and stderr)."""
        p = run("podman", "logs", name, check=False)
        return p.stdout + p.stderr

    def exec(self, name: str, *args: str, check: bool = False,
             stdin: str | None = None) -> subprocess.CompletedProcess[str]:  # fmt: skip
        """A command run inside a container (its user, its root file system)."""
        flags = ["-i"] if stdin is not None else []
        return run("podman", "exec", *flags, name, *args, check=check, stdin=stdin)

    def state(self, name: str) -> dict[str, Any]:
        """podman's state of a container (Status, ExitCode, ...)."""
        out = run("podman", "inspect", name, "--format", "{{json .State}}").stdout
        state: dict[str, Any] = json.loads(out)
        return state
