"""The deployment as an operator runs it: the image built from ``docker/Dockerfile`` as it is,
``docker/compose.yaml`` brought up as it is with podman-compose (3 planner replicas behind
nginx), then, through nginx on 127.0.0.1: the square planned and checked, requests spread over
the replicas, a stopped replica that costs no request, a read-only root and a non-root process,
and a SIGTERM that lets an in-flight plan finish. Everything is torn down at the end, also on
failure.

Marked ``deploy``: deselected from the default run (``make test``), run by ``make test-deploy``
(which first makes the base images with ``docker/local-images.sh``) and by CI. Where podman or
podman-compose is missing the module skips, with the reason (a failure in CI).

Each replica's readiness (container start to the first passing ``/readyz`` health check) is
measured and reported; issue 14 bounds it by :data:`READY_BOUND_S`, asserted once
:data:`ASSERT_READY_BOUND` is switched on (when the image carries the compiled IK kernels).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
import uuid
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest

import hiika
from tests.deploy.stack import (
    NGINX_IMAGE,
    PORT,
    PYTHON_IMAGE,
    Stack,
    build_image,
    environment,
    podman_compose,
)
from tests.trajectory_checks import (
    PRECISION,
    PRECISION_ROTATION,
    check_document,
    limits_of_request,
    waypoints_of_request,
)

pytestmark = pytest.mark.deploy

#: Issue 14: a new container is ready in under 10 s on 2 cores.
READY_BOUND_S = 10.0
#: Assert READY_BOUND_S (else the figure is only reported): on once the image compiles the IK
#: kernels at build time; today each pool process compiles them at start (about 90 s).
ASSERT_READY_BOUND = False
#: How long the replicas may take to become healthy: compose's start period (120 s) plus its
#: three retries at 10 s, and as much again for 3 replicas compiling at once on 2 cores.
HEALTH_TIMEOUT_S = 300.0
REPLICAS = 3  # compose.yaml's deploy.replicas
UID = "10001"  # docker/Dockerfile's USER
SAMPLE_PERIOD = 0.004  # s, README "Planning": the default sample_period
BASE = f"http://127.0.0.1:{PORT}"

if shutil.which("podman") is None:
    pytest.skip("podman is not installed (apt-get install podman)", allow_module_level=True)
if podman_compose() is None:
    pytest.skip("podman-compose is not installed (pip install podman-compose)",
                allow_module_level=True)  # fmt: skip

#: A client run inside one replica against another by its container name (the compose
#: network's DNS): it prints the status and the number of samples of a plan request read from
#: stdin. Inside the stack, so that the request needs no route from the host to a replica.
CLIENT = """
import json, sys, urllib.error, urllib.request
req = urllib.request.Request(sys.argv[1], data=sys.stdin.buffer.read(),
                             headers={"Content-Type": "application/json"})
try:
    with urllib.request.urlopen(req, timeout=60) as r:
        print(r.status, len(json.load(r)["time_from_start"]))
except urllib.error.HTTPError as e:
    print(e.code, e.read().decode()[:500])
"""


def _report(request: pytest.FixtureRequest, line: str) -> None:
    """A line in pytest's terminal output (measured figures; not an assertion)."""
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(f"[deploy] {line}")


@pytest.fixture(scope="module")
def stack(request: pytest.FixtureRequest) -> Iterator[Stack]:
    """The image built, compose up, every replica and nginx healthy; down at the end."""
    for image in (PYTHON_IMAGE, NGINX_IMAGE):
        if subprocess.run(["podman", "image", "exists", image], env=environment()).returncode != 0:
            pytest.fail(f"image {image} is missing: run docker/local-images.sh first "
                        "(make test-deploy does)")  # fmt: skip
    build_s = build_image()
    _report(request, f"image built from docker/Dockerfile in {build_s:.0f} s")
    s = Stack(project=f"hiika-deploy-{os.getpid()}")
    try:
        s.up()
        assert len(s.planners) == REPLICAS and s.nginx, (s.planners, s.nginx)
        s.ready_s = s.wait_healthy(s.planners, HEALTH_TIMEOUT_S)
        s.wait_healthy([s.nginx], 60)
        for name, seconds in s.ready_s.items():
            _report(request, f"{name}: ready {seconds:.1f} s after its container started")
        yield s
    finally:
        s.down()


@pytest.fixture(scope="module")
def client(stack: Stack) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=BASE, timeout=60) as c:
        yield c


def _check(doc: dict[str, Any], body: dict[str, Any]) -> None:
    """The plan document judged from its JSON alone (tests/trajectory_checks.py)."""
    robot = hiika.load_robot(doc["robot"])
    interp = doc.get("interpolation", {})
    start = doc.get("start", {}).get("positions")
    check_document(
        robot,
        waypoints_of_request(doc),
        body,
        limits_of_request(robot, doc),
        sample_period=doc.get("sample_period", SAMPLE_PERIOD),
        start=None if start is None else np.array(start),
        precision=interp.get("precision", PRECISION),
        precision_rotation=interp.get("precision_rotation", PRECISION_ROTATION),
    ).raise_failures()


def test_every_replica_becomes_ready(stack: Stack, request: pytest.FixtureRequest) -> None:
    assert sorted(stack.ready_s) == stack.planners
    worst = max(stack.ready_s.values())
    _report(request, f"slowest replica ready after {worst:.1f} s (issue 14: < {READY_BOUND_S} s)")
    if ASSERT_READY_BOUND:
        assert worst < READY_BOUND_S, stack.ready_s


def test_the_square_is_planned_through_nginx(client: httpx.Client) -> None:
    listing = client.get("/v1/examples")
    assert listing.status_code == 200, listing.text
    names = [e["name"] for e in listing.json()["examples"]]
    assert "square" in names, names
    doc = client.get("/v1/examples/square").json()
    resp = client.post("/v1/plan", json=doc)
    assert resp.status_code == 200, resp.text
    assert resp.headers.get("X-Request-ID")
    _check(doc, resp.json())


def test_requests_spread_over_the_replicas(stack: Stack, client: httpx.Client) -> None:
    """Each request carries its own X-Request-ID, which the replica that served it logs."""
    ids = [f"spread-{uuid.uuid4().hex}" for _ in range(8 * REPLICAS)]
    for rid in ids:
        resp = client.get("/v1/robots", headers={"X-Request-ID": rid})
        assert resp.status_code == 200 and resp.headers["X-Request-ID"] == rid, resp.text
    time.sleep(1.0)  # the last access lines reach podman's log files
    served = {name: sum(rid in stack.logs(name) for rid in ids) for name in stack.planners}
    assert sum(served.values()) == len(ids), served  # each logged by exactly one replica
    assert all(n > 0 for n in served.values()), served


def test_the_root_is_read_only_and_the_service_is_not_root(stack: Stack) -> None:
    name = stack.planners[0]
    touch = stack.exec(name, "touch", "/x")
    assert touch.returncode != 0 and "Read-only file system" in touch.stderr, touch
    assert stack.exec(name, "touch", "/tmp/x").returncode == 0  # the tmpfs is writable
    # Every process of the container (the init, uvicorn, the pool) runs as the image's user.
    script = ("import pathlib\n"
              "for p in pathlib.Path('/proc').glob('[0-9]*'):\n"
              "    try:\n"
              "        uid = (p / 'status').read_text().split('Uid:')[1].split()[0]\n"
              "        cmd = (p / 'cmdline').read_bytes().replace(b'\\0', b' ').decode()\n"
              "    except (OSError, IndexError):\n"
              "        continue\n"
              "    print(uid, cmd)\n")  # fmt: skip
    out = stack.exec(name, "python", "-c", script, check=True).stdout.splitlines()
    procs = [line.split(" ", 1) for line in out if line.strip()]
    assert any("-m api" in cmd for _, cmd in procs), procs
    assert all(uid == UID for uid, _ in procs), procs


def _in_flight(stack: Stack, name: str) -> float:
    """The replica's hiika_jobs_in_flight gauge (its /metrics, read inside it)."""
    read = ("import urllib.request as u\n"
            "print(u.urlopen('http://127.0.0.1:8000/metrics', timeout=5).read().decode())")
    out = stack.exec(name, "python", "-c", read, check=True).stdout
    for line in out.splitlines():
        if line.startswith("hiika_jobs_in_flight "):
            return float(line.split()[1])
    raise AssertionError(f"no hiika_jobs_in_flight in {name}'s /metrics")


def _long_plan() -> dict[str, Any]:
    """A plan of several seconds: the circle example at 1 ms samples, tight precision and a
    tenth of the limits (so many path samples and long timing)."""
    from api.examples import examples

    doc = dict(examples()["circle"]["request"])
    doc.update(
        sample_period=0.001,
        deadline_s=30,
        interpolation={"densify": True, "precision": 1.5e-4, "precision_rotation": 1.5e-3},
        limits={"velocity_scale": 0.1, "acceleration_scale": 0.1, "jerk_scale": 0.1},
    )
    return doc


def test_sigterm_lets_an_in_flight_plan_finish(stack: Stack) -> None:
    """A replica that gets SIGTERM (a rolling update, ``podman stop``) answers the plan it holds
    with 200 before it exits."""
    target, peer = stack.planners[0], stack.planners[1]
    body = json.dumps(_long_plan())
    client = subprocess.Popen(
        ["podman", "exec", "-i", peer, "python", "-c", CLIENT, f"http://{target}:8000/v1/plan"],
        env=environment(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        assert client.stdin is not None
        client.stdin.write(body)
        client.stdin.close()
        end = time.monotonic() + 30
        while _in_flight(stack, target) < 1:
            assert client.poll() is None, "the plan ended before it was seen in flight"
            assert time.monotonic() < end, "the plan never showed in flight"
            time.sleep(0.2)
        subprocess.run(["podman", "kill", "--signal", "TERM", target], env=environment(),
                       check=True, capture_output=True)  # fmt: skip
        out, err = client.communicate(timeout=90)
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    assert client.returncode == 0, err
    status, samples = out.split()[:2]
    assert status == "200", out
    assert int(samples) > 1000, out
    # The replica did go: its log says uvicorn shut down after the response.
    assert "Shutting down" in stack.logs(target) or "shutdown" in stack.logs(target).lower()


def test_a_stopped_replica_costs_no_request(stack: Stack, client: httpx.Client) -> None:
    stopped = stack.planners[-1]
    subprocess.run(["podman", "stop", "-t", "20", stopped], env=environment(), check=True,
                   capture_output=True)  # fmt: skip
    assert stack.state(stopped)["Status"] == "exited"
    statuses = [client.get("/v1/robots").status_code for _ in range(6 * REPLICAS)]
    assert statuses == [200] * len(statuses), statuses
    doc = client.get("/v1/examples/square").json()
    resp = client.post("/v1/plan", json=doc)
    assert resp.status_code == 200, resp.text
