"""The deployment as an operator runs it: the image built from ``docker/Dockerfile`` as it is,
``docker/compose.yaml`` brought up as it is with podman-compose (3 planner replicas behind
nginx), then, through nginx on 127.0.0.1: the square planned and checked, requests spread over
the replicas, a stopped replica that costs no request, a read-only root and a non-root process,
and a SIGTERM that lets an in-flight plan finish. Everything is torn down at the end, also on
failure.

Marked ``deploy``: deselected from the default run (``make test``), run by ``make test-deploy``
(which first makes the base images with ``docker/local-images.sh``) and by CI. Where podman or
podman-compose is missing the tests skip, with the reason (a failure in CI).

Readiness (container start to the first passing ``/readyz`` health check) is measured and
reported twice: for the 3 replicas starting at once with compose (3 servers, 6 pool processes
on 2 cores), and for one replica restarted while the others run, which issue 14 bounds by
:data:`READY_BOUND_S`. Ready means ready to plan: each replica's first plan is a 200.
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
    PLANNER_IMAGE,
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

#: Issue 14: a new container is ready in under 10 s on 2 cores (a replica that restarts).
READY_BOUND_S = 10.0
#: How long the replicas starting at once may take to become healthy: compose's start period
#: (30 s) and its three retries at 10 s.
HEALTH_TIMEOUT_S = 60.0
REPLICAS = 3  # compose.yaml's deploy.replicas
UID = "10001"  # docker/Dockerfile's USER
SAMPLE_PERIOD = 0.004  # s, README "Planning": the default sample_period
BASE = f"http://127.0.0.1:{PORT}"


#: A client run inside one replica against another by its container name (the compose
#: network's DNS), so that no route from the host to a replica is needed. It reads a plan
#: request (one line) from stdin, sends the headers and the first half of the body, says
#: "sent", waits for a line on stdin, sends the rest and prints the status and the number of
#: samples: the request is in flight (admitted, its body being read) for as long as the test
#: wants, whatever the plan's own duration.
CLIENT = """
import http.client, json, sys
host, body = sys.argv[1], sys.stdin.readline().strip().encode()
conn = http.client.HTTPConnection(host, 8000, timeout=60)
conn.putrequest("POST", "/v1/plan")
conn.putheader("Content-Type", "application/json")
conn.putheader("Content-Length", str(len(body)))
conn.endheaders()
conn.send(body[: len(body) // 2])
print("sent", flush=True)
sys.stdin.readline()
conn.send(body[len(body) // 2 :])
r = conn.getresponse()
data = r.read()
print(r.status, len(json.loads(data)["time_from_start"]) if r.status == 200 else data[:300])
"""


def _report(request: pytest.FixtureRequest, line: str) -> None:
    """A line on the terminal, past pytest's capture (measured figures, not assertions)."""
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    if capture is None or reporter is None:
        return
    with capture.global_and_fixture_disabled():
        reporter.write_line(f"[deploy] {line}")


@pytest.fixture(scope="module")
def stack(request: pytest.FixtureRequest) -> Iterator[Stack]:
    """The image built, compose up, every replica and nginx healthy; down at the end.

    Skips (in CI: fails) where podman or podman-compose is missing; here, not at the module's
    import, so that the default run, which deselects this module, reports no skip."""
    if shutil.which("podman") is None:
        pytest.skip("podman is not installed (apt-get install podman)")
    if podman_compose() is None:
        pytest.skip("podman-compose is not installed (pip install podman-compose)")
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
        s.first_plans = first_plans(s)
        for name, (status, seconds) in s.first_plans.items():
            _report(request, f"{name}: first plan (the square): {status} after {seconds:.1f} s")
        yield s
    finally:
        s.down()


#: The square planned inside a replica (127.0.0.1:8000) at the service's largest deadline;
#: prints the status.
FIRST_PLAN = """
import json, sys, urllib.error, urllib.request
base = "http://127.0.0.1:8000/v1"
doc = json.load(urllib.request.urlopen(base + "/examples/square", timeout=10))
doc["deadline_s"] = 30
req = urllib.request.Request(base + "/plan", data=json.dumps(doc).encode(),
                             headers={"Content-Type": "application/json"})
try:
    print(urllib.request.urlopen(req, timeout=60).status)
except urllib.error.HTTPError as e:
    print(e.code)
"""


def first_plans(stack: Stack) -> dict[str, tuple[str, float]]:
    """Per replica, all at once: the status of its first plan (the square) and the seconds it
    took. Ready must mean ready to plan: nothing is left to compile after /readyz."""
    t0 = time.monotonic()
    procs = {name: subprocess.Popen(["podman", "exec", name, "python", "-c", FIRST_PLAN],
                                    env=environment(), stdout=subprocess.PIPE, text=True)
             for name in stack.planners}  # fmt: skip
    return {name: (p.communicate(timeout=120)[0].strip(), time.monotonic() - t0)
            for name, p in procs.items()}  # fmt: skip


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
    _report(request, f"slowest of {REPLICAS} replicas started at once: ready after {worst:.1f} s")
    # Ready means ready to plan: each replica's first plan succeeds, at the first try.
    assert all(st == "200" for st, _ in stack.first_plans.values()), stack.first_plans


def test_the_square_is_planned_through_nginx(client: httpx.Client,
                                             request: pytest.FixtureRequest) -> None:  # fmt: skip
    listing = client.get("/v1/examples")
    assert listing.status_code == 200, listing.text
    names = [e["name"] for e in listing.json()["examples"]]
    assert "square" in names, names
    doc = client.get("/v1/examples/square").json()
    resp = client.post("/v1/plan", json=doc)
    assert resp.status_code == 200, resp.text
    assert resp.headers.get("X-Request-ID")
    _check(doc, resp.json())
    _report(request, f"the square through nginx: {resp.elapsed.total_seconds():.2f} s")


def served_by(stack: Stack, client: httpx.Client, n: int) -> dict[str, int]:
    """Send ``n`` requests through nginx, each with its own X-Request-ID, and count per replica
    the ones it logged; each must be logged by exactly one."""
    ids = [f"spread-{uuid.uuid4().hex}" for _ in range(n)]
    for rid in ids:
        resp = client.get("/v1/robots", headers={"X-Request-ID": rid})
        assert resp.status_code == 200 and resp.headers["X-Request-ID"] == rid, resp.text
    time.sleep(1.0)  # the last access lines reach podman's log files
    served = {name: sum(rid in stack.logs(name) for rid in ids) for name in stack.planners}
    assert sum(served.values()) == len(ids), served
    return served


def test_requests_spread_over_the_replicas(stack: Stack, client: httpx.Client) -> None:
    served = served_by(stack, client, 8 * REPLICAS)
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
              "        uids = (p / 'status').read_text().split('Uid:')[1].splitlines()[0]\n"
              "        cmd = (p / 'cmdline').read_bytes().replace(b'\\0', b' ').decode()\n"
              "    except (OSError, IndexError):\n"
              "        continue\n"
              "    print(','.join(uids.split()), ' '.join(cmd.split()))\n")  # fmt: skip
    out = stack.exec(name, "python", "-c", script, check=True).stdout.splitlines()
    procs = [line.split(" ", 1) for line in out if line.strip()]
    assert any(cmd.endswith("-m api") for _, cmd in procs), procs
    # Real, effective, saved and file-system uid of each.
    assert [p for p in procs if p[0] != ",".join([UID] * 4)] == [], procs


def test_a_stopped_replica_costs_no_request(stack: Stack, client: httpx.Client) -> None:
    stopped = stack.planners[-1]
    subprocess.run(["podman", "stop", "-t", "20", stopped], env=environment(), check=True,
                   capture_output=True)  # fmt: skip
    assert stack.state(stopped)["Status"] == "exited"
    statuses = [client.get("/v1/robots").status_code for _ in range(6 * REPLICAS)]
    assert statuses == [200] * len(statuses), (statuses, stack.logs(stack.nginx)[-3000:])
    doc = client.get("/v1/examples/square").json()
    resp = client.post("/v1/plan", json=doc)
    assert resp.status_code == 200, resp.text


def test_a_restarted_replica_is_ready_within_the_bound(
    stack: Stack, client: httpx.Client, request: pytest.FixtureRequest
) -> None:
    """The replica stopped above starts again (a crash, an OOM kill, a rolling update) while the
    others serve: it is healthy within READY_BOUND_S of its start, and plans at once."""
    name = stack.planners[-1]
    assert stack.state(name)["Status"] == "exited", "run after the stopped-replica test"
    subprocess.run(["podman", "start", name], env=environment(), check=True,
                   capture_output=True)  # fmt: skip
    seconds = stack.wait_healthy([name], HEALTH_TIMEOUT_S)[name]
    _report(request, f"{name} restarted: ready {seconds:.1f} s after its container started "
                     f"(issue 14: < {READY_BOUND_S} s)")  # fmt: skip
    assert seconds < READY_BOUND_S
    out = stack.exec(name, "python", "-c", FIRST_PLAN, check=True)
    assert out.stdout.strip() == "200", out
    # A container started again may have a new address, and nginx resolved "planner" when it
    # started: the README's step after recreating or scaling replicas is to restart nginx.
    # Then the restarted replica gets its share of the traffic through nginx.
    subprocess.run(["podman", "restart", "-t", "5", stack.nginx], env=environment(),
                   check=True, capture_output=True)  # fmt: skip
    stack.wait_healthy([stack.nginx], 60)
    served = served_by(stack, client, 8 * REPLICAS)
    assert served[name] > 0, served


def test_sigterm_lets_an_in_flight_plan_finish(stack: Stack) -> None:
    """A replica that gets SIGTERM (a rolling update, ``podman stop``) keeps running while it
    answers the plan it holds, with 200, and exits after."""
    target, peer = stack.planners[0], stack.planners[1]
    from api.examples import examples

    doc = examples()["circle"]["request"]
    client = subprocess.Popen(
        ["podman", "exec", "-i", peer, "python", "-c", CLIENT, target],
        env=environment(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert client.stdin is not None and client.stdout is not None
        client.stdin.write(json.dumps(doc) + "\n")
        client.stdin.flush()
        assert client.stdout.readline().strip() == "sent"
        time.sleep(1.0)  # the headers and half the body are in: uvicorn holds an open request
        sent_at = time.time() - 1.0
        subprocess.run(["podman", "kill", "--signal", "TERM", target], env=environment(),
                       check=True, capture_output=True)  # fmt: skip
        time.sleep(1.0)  # uvicorn has begun its shutdown: it stops accepting, drains the rest
        assert stack.state(target)["Running"], "the replica exited with a plan in flight"
        client.stdin.write("go\n")
        client.stdin.flush()
        out, err = client.communicate(timeout=60)  # closes stdin
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    assert client.returncode == 0, err
    status, samples = out.split()[:2]
    assert status == "200", out
    assert int(samples) > 2, out
    logs = stack.logs(target)
    assert "Shutting down" in logs, logs[-2000:]
    # A drained stop is a clean exit, under compose's init too (not 143, reported as a
    # failure); the restart policy (unless-stopped) then starts the replica again.
    codes: list[str] = []
    for _ in range(100):
        codes = subprocess.run(
            ["podman", "events", "--stream=false", "--since", f"{int(sent_at)}",
             "--filter", f"container={target}", "--filter", "event=died",
             "--format", "{{.ContainerExitCode}}"],
            env=environment(), capture_output=True, text=True, check=True,
        ).stdout.split()  # fmt: skip
        if codes:
            break
        time.sleep(0.2)
    assert codes[:1] == ["0"], codes


def test_without_a_writable_tmp_the_container_says_what_it_needs(stack: Stack) -> None:
    """The image needs a writable /tmp (compose gives it a tmpfs): without one it exits 1 at
    once, naming the fix, rather than starting workers that would compile the kernels."""
    p = subprocess.run(["podman", "run", "--rm", "--read-only", "--read-only-tmpfs=false",
                        PLANNER_IMAGE], env=environment(), capture_output=True, text=True,
                       timeout=120)  # fmt: skip
    assert p.returncode == 1, (p.returncode, p.stderr[-2000:])
    assert "/tmp must be writable" in p.stderr and "--tmpfs /tmp" in p.stderr, p.stderr
