"""docker/nginx.conf in front of two real replicas on loopback: request ids pass through, the
load is spread (least_conn), and nginx's own refusals are problem+json like the service's.

The config under test is the shipped file with only the addresses changed: the upstream
``planner:8000`` becomes the two replicas, ``listen 8080`` a free loopback port, and the pid and
temporary paths a temporary directory. Skipped when nginx is not installed.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import httpx
import pytest
from live_server import HOST, LiveServer, free_port, live_server

from api.examples import square

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
NGINX_CONF = ROOT / "docker" / "nginx.conf"
NGINX = shutil.which("nginx", path=f"{os.environ.get('PATH', '')}:/usr/sbin")
if NGINX is None:
    pytest.skip("nginx is not installed (apt-get install nginx-light): proxy not tested",
                allow_module_level=True)  # fmt: skip
PROBLEM = "application/problem+json"


def _config(upstreams: list[str], port: int, run_dir: Path) -> str:
    text = NGINX_CONF.read_text()
    servers = "".join(f"server {u};\n        " for u in upstreams).rstrip()
    out = text.replace("server planner:8000;", servers)
    out = out.replace("listen 8080;", f"listen {HOST}:{port};")
    out = re.sub(r"/tmp/", f"{run_dir}/", out)
    out = out.replace("access_log /dev/stdout json;", f"access_log {run_dir}/access.log json;")
    assert out.count(str(run_dir)) >= 7
    return out


@contextmanager
def nginx(upstreams: list[str], run_dir: Path) -> Iterator[str]:
    """Run nginx with the shipped config pointed at ``upstreams``; yield its base URL."""
    run_dir.mkdir(parents=True, exist_ok=True)
    port = free_port()
    conf = run_dir / "nginx.conf"
    conf.write_text(_config(upstreams, port, run_dir))
    # As root, nginx's workers would drop to "nobody", which cannot write in the test's
    # private temporary directory: keep them as the user running the test.
    directives = "daemon off;" + (" user root;" if os.geteuid() == 0 else "")
    proc = subprocess.Popen([NGINX, "-e", "stderr", "-p", str(run_dir), "-c", str(conf),
                             "-g", directives], stderr=subprocess.PIPE)  # fmt: skip
    base = f"http://{HOST}:{port}"
    try:
        end = time.monotonic() + 20
        while True:
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            try:
                if httpx.get(f"{base}/nginx-health", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() < end, "nginx did not start"
            time.sleep(0.05)
        yield base
    finally:
        proc.send_signal(signal.SIGQUIT)  # graceful stop
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, list[LiveServer]]]:
    """Two replicas (one worker each) behind nginx: (proxy base URL, replicas)."""
    root = tmp_path_factory.mktemp("proxy")
    with ExitStack() as stack:
        replicas = [stack.enter_context(live_server(root / f"replica{i}.log", HIIKA_WORKERS="1"))
                    for i in range(2)]  # fmt: skip
        base = stack.enter_context(nginx([r.base.removeprefix("http://") for r in replicas],
                                         root / "nginx"))  # fmt: skip
        yield base, replicas


def _log_lines(server: LiveServer) -> list[dict]:
    return [json.loads(x) for x in server.log.read_text().splitlines() if x.startswith("{")]


def test_a_plan_through_the_proxy_keeps_its_request_id(
    stack: tuple[str, list[LiveServer]],
) -> None:
    base, replicas = stack
    headers = {"x-request-id": "through-nginx-1", "accept-encoding": "gzip"}
    resp = httpx.post(f"{base}/v1/plan", json=square(), timeout=60, headers=headers)
    assert resp.status_code == 200, resp.text
    assert resp.headers["x-request-id"] == "through-nginx-1"
    assert resp.headers.get("content-encoding") == "gzip"
    assert len(resp.json()["time_from_start"]) > 1
    time.sleep(0.2)
    seen = [x for r in replicas for x in _log_lines(r) if x.get("request_id") == "through-nginx-1"]
    assert any(x.get("path") == "/v1/plan" for x in seen)


def test_without_a_request_id_nginx_makes_one_and_the_service_uses_it(
    stack: tuple[str, list[LiveServer]],
) -> None:
    base, replicas = stack
    resp = httpx.get(f"{base}/v1/robots", timeout=30)
    assert resp.status_code == 200
    rid = resp.headers["x-request-id"]
    assert re.fullmatch(r"[0-9a-f]{32}", rid), rid
    time.sleep(0.2)
    assert any(x.get("request_id") == rid for r in replicas for x in _log_lines(r))


def test_least_conn_spreads_concurrent_plans_over_both_replicas(
    stack: tuple[str, list[LiveServer]],
) -> None:
    base, replicas = stack
    statuses: list[int] = []

    def one(i: int) -> None:
        with httpx.Client(timeout=60) as c:
            r = c.post(f"{base}/v1/plan", json=square(), headers={"x-request-id": f"spread-{i}"})
            statuses.append(r.status_code)

    threads = [threading.Thread(target=one, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert statuses == [200] * 8
    time.sleep(0.2)
    per_replica = [
        {x["request_id"] for x in _log_lines(r) if str(x.get("request_id")).startswith("spread-")
         and x.get("path") == "/v1/plan"}
        for r in replicas
    ]  # fmt: skip
    assert all(per_replica), per_replica
    assert set.union(*per_replica) == {f"spread-{i}" for i in range(8)}


def test_bodies_too_large_are_refused_as_problems_by_the_service_then_by_nginx(
    stack: tuple[str, list[LiveServer]],
) -> None:
    base, _ = stack
    headers = {"content-type": "application/json"}
    # Between the service's limit (2 000 000 bytes) and nginx's (2 MiB): the service answers.
    mid = httpx.post(f"{base}/v1/plan", content=b" " * 2_050_000, headers=headers, timeout=30)
    # Beyond 2 MiB: nginx answers, in the same shape.
    big = httpx.post(f"{base}/v1/plan", content=b" " * 3_000_000, headers=headers, timeout=30)
    for resp in (mid, big):
        assert resp.status_code == 413
        assert resp.headers["content-type"].startswith(PROBLEM)
        body = resp.json()
        assert body["type"].endswith("/body-too-large") and body["errors"][0]["loc"] == ["body"]
        assert body["request_id"] == resp.headers["x-request-id"]
    assert "proxy" not in mid.json()["detail"] and "proxy" in big.json()["detail"]


def test_no_replica_answering_is_a_503_problem(tmp_path: Path) -> None:
    closed = f"{HOST}:{free_port()}"
    with nginx([closed], tmp_path / "nginx") as base:
        resp = httpx.get(f"{base}/v1/robots", timeout=30, headers={"x-request-id": "no-upstream"})
    assert resp.status_code == 503
    assert resp.headers["content-type"].startswith(PROBLEM)
    assert resp.headers["retry-after"] == "1"
    assert resp.headers["x-request-id"] == "no-upstream"
    body = resp.json()
    assert body["request_id"] == "no-upstream" and body["errors"][0]["loc"] == ["server"]
