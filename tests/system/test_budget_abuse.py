"""The issue's costly requests against the real server: a 422 each, and the workers stay small.

Each request is a few kilobytes that asked for gigabytes before the budget (planner.budget)
and the schema's physical ranges: it now gets a 422 naming the field that drives it, and the
peak resident memory of every pool worker (``VmHWM`` in /proc, the high-water mark since the
process started) stays under a bound that the unbounded requests blew through (2 to 5 GB).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from live_server import LiveServer, live_server, pool_workers

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
PROBLEM = "application/problem+json"

#: The peak memory a worker may reach over the whole module [bytes]: the idle worker (its
#: imports and compiled kernels, about 230 MB) and the default work allowance (256 MiB).
PEAK_RSS = 600 * 2**20


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A server with 2 workers, as the issue's."""
    log = tmp_path_factory.mktemp("budget") / "server.log"
    with live_server(log, HIIKA_WORKERS="2", HIIKA_QUEUE_LIMIT="8") as s:
        yield s


@pytest.fixture(scope="module")
def square10() -> dict[str, Any]:
    """The shipped square's first 10 waypoints."""
    doc = json.loads((ROOT / "examples" / "square.json").read_text())
    return {"robot": doc["robot"], "waypoints": doc["waypoints"][:10]}


def _peak_rss(pid: int) -> int:
    """VmHWM of a process [bytes]."""
    for line in (Path("/proc") / str(pid) / "status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise AssertionError(f"no VmHWM for {pid}")


ATTACKS = {
    "velocity_scale 1e-4": ({"limits": {"velocity_scale": 1e-4}},
                            ["body", "limits", "velocity_scale"]),
    "velocity_scale 1e-9": ({"limits": {"velocity_scale": 1e-9}},
                            ["body", "limits", "velocity_scale"]),
    "velocity_scale 4e-4": ({"limits": {"velocity_scale": 4e-4}},
                            ["body", "limits", "velocity_scale"]),
    # Within the schema, beyond the budget: refused after TOPP-RA, before the check grid.
    "velocity_scale 1e-3": ({"limits": {"velocity_scale": 1e-3}},
                            ["body", "limits", "velocity_scale"]),
    "max_step_translation 1e-12": ({"interpolation": {"max_step_translation": 1e-12}},
                                   ["body", "interpolation", "max_step_translation"]),
    "max_step_translation 1e-7": ({"interpolation": {"max_step_translation": 1e-7}},
                                  ["body", "interpolation", "max_step_translation"]),
    "velocity 1e-20": ({"limits": {"velocity": [1e-20] * 6}},
                       ["body", "limits", "velocity", 0]),
    "acceleration 1e308": ({"limits": {"acceleration": [1e308] * 6}},
                           ["body", "limits", "acceleration", 0]),
    # Our own: a tiny jerk makes the smoothing window a / j last for days.
    "jerk 0.11 with acceleration 1e4": ({"limits": {"jerk": [0.11] * 6,
                                                    "acceleration": [1e4] * 6}},
                                        ["body", "limits", "acceleration"]),
}  # fmt: skip


@pytest.mark.parametrize("name", list(ATTACKS))
def test_a_costly_request_is_a_422_naming_its_field(
    server: LiveServer, square10: dict[str, Any], name: str
) -> None:
    edit, loc = ATTACKS[name]
    resp = httpx.post(f"{server.base}/v1/plan", json={**square10, **edit}, timeout=60)
    assert resp.status_code == 422, resp.text
    assert resp.headers["content-type"].startswith(PROBLEM)
    locs = [e["loc"] for e in resp.json()["errors"]]
    assert loc in locs or any(loc == got[: len(loc)] for got in locs), locs


def test_a_fine_step_on_a_long_path_is_a_422(server: LiveServer,
                                             square10: dict[str, Any]) -> None:  # fmt: skip
    wps = square10["waypoints"]
    doc = {**square10, "waypoints": [wps[0], wps[5]] * 60,
           "interpolation": {"max_step_translation": 1e-5}}  # fmt: skip
    resp = httpx.post(f"{server.base}/v1/plan", json=doc, timeout=60)
    assert resp.status_code == 422, resp.text
    assert resp.json()["errors"][0]["loc"] == ["body", "interpolation", "max_step_translation"]


def test_the_workers_peak_memory_stays_bounded(
    server: LiveServer, square10: dict[str, Any]
) -> None:
    """After every attack (this test runs last in the module), and one ordinary plan."""
    resp = httpx.post(f"{server.base}/v1/plan", json=square10, timeout=60)
    assert resp.status_code == 200, resp.text
    workers = pool_workers(server.proc.pid)
    assert workers, "no pool workers found"
    peaks = {pid: _peak_rss(pid) for pid in workers}
    assert max(peaks.values()) < PEAK_RSS, peaks
