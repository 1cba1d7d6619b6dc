"""The command line and the HTTP service read the plan request the same way.

The same documents, as the same bytes, go to ``python -m planner plan FILE`` (a subprocess)
and to ``POST /v1/plan`` (the app with its real process pool): both must accept the same
ones (and plan them to the same trajectory) and reject the same ones, with the same error
locations and types. The set holds the places where the three old validators disagreed: the
sample period floor (1 ms over HTTP, 0.1 ms in the CLI), the quaternion norm just outside its
tolerance (and beyond the HTTP schema's old per-component bound), ``joint_names`` in an
inline robot, plus an unknown key at each level, a NaN, a string for a number, and
waypoint 3's orientation; and the process fields (blend radii, speeds, the tolerance about
tool z, tool limits, the start's velocities and accelerations), valid and out of bounds.
"""

from __future__ import annotations

import copy
import json
import math
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from api import Settings, create_app
from api.examples import TWO_POINTS
from hiika import load_robot
from planner.types import format_loc

ROOT = Path(__file__).resolve().parents[1]
SQUARE = json.loads((ROOT / "examples" / "square.json").read_text())

#: A CLI error line: ``  at waypoints[3].orientation (quaternion_norm): message``.
_LINE = re.compile(r"^  at (\S+) \((\w+)\): ", re.MULTILINE)


def _two_points() -> dict[str, Any]:
    return copy.deepcopy({k: v for k, v in TWO_POINTS.items() if k != "layout"})


def _five_points() -> dict[str, Any]:
    """The first five waypoints of the paper's square, so that there is a waypoint 3."""
    return {"robot": "paper-arm", "waypoints": copy.deepcopy(SQUARE["waypoints"][:5]),
            "interpolation": {"densify": False}}  # fmt: skip


def _inline_robot(**extra: Any) -> dict[str, Any]:
    d = load_robot("paper-arm").to_dict()
    return {
        "name": "mine",
        "dh": {k: d["dh"][k] for k in ("a", "alpha", "d", "theta_offset")},
        "flange": {"a": 0.1415, "alpha": math.pi / 2, "d": 0.0, "theta": math.pi},
        "limits": d["limits"],
        **extra,
    }


def _with(doc: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """A copy of ``doc`` with the value at a dotted path (digits index lists) set."""
    out = copy.deepcopy(doc)
    node: Any = out
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
    node[int(keys[-1]) if keys[-1].isdigit() else keys[-1]] = value
    return out


def _scaled_quaternion(doc: dict[str, Any], i: int, norm: float) -> dict[str, Any]:
    out = copy.deepcopy(doc)
    q = out["waypoints"][i]["orientation"]
    n = math.sqrt(sum(v * v for v in q.values()))
    for k in q:
        q[k] *= norm / n
    return out


def _process_fields() -> dict[str, Any]:
    """Two points with every process field set, each within its bounds."""
    doc = _with(_two_points(), "blend_radius", 0.002)
    doc = _with(doc, "orientation_tolerance", {"about_tool_z": 0.0})
    doc = _with(doc, "tool_limits", {"linear_speed": 0.5, "angular_acceleration": 100.0})
    doc = _with(doc, "waypoints.0.speed", 0.5)
    doc = _with(doc, "waypoints.0.blend_radius", 0.0)
    return _with(doc, "waypoints.1.orientation_tolerance", {"about_tool_z": 0.0})


TWO = _two_points()
ROBOT = _inline_robot()

#: name -> (document, the error locations expected; [] means accepted and planned).
DOCUMENTS: dict[str, tuple[dict[str, Any], list[tuple[str | int, ...]]]] = {
    "two points": (TWO, []),
    "five points of the square": (_five_points(), []),
    "sample_period 1 ms": (_with(TWO, "sample_period", 0.001), []),
    "sample_period 0.5 ms": (_with(TWO, "sample_period", 0.0005), [("sample_period",)]),
    "quaternion norm 1 + 0.9e-3": (_scaled_quaternion(TWO, 1, 1 + 0.9e-3), []),
    "quaternion norm 1 + 1.1e-3": (_scaled_quaternion(TWO, 1, 1 + 1.1e-3),
                                   [("waypoints", 1, "orientation")]),
    "quaternion norm 1 - 1.1e-3": (_scaled_quaternion(TWO, 1, 1 - 1.1e-3),
                                   [("waypoints", 1, "orientation")]),
    "quaternion w 1.02 (beyond the old HTTP bound)": (
        _with(TWO, "waypoints.0.orientation", {"w": 1.02, "x": 0.0, "y": 0.0, "z": 0.0}),
        [("waypoints", 0, "orientation")]),
    "waypoint 3 orientation": (_scaled_quaternion(_five_points(), 3, 1.01),
                               [("waypoints", 3, "orientation")]),
    "inline robot with joint_names": (
        _with(TWO, "robot", _inline_robot(joint_names=list("abcdef"), description="a copy")), []),
    "inline robot with 5 joint_names": (
        _with(TWO, "robot", _inline_robot(joint_names=list("abcde"))),
        [("robot", "joint_names")]),
    "inline robot outside the family": (
        _with(_with(TWO, "robot", ROBOT), "robot.dh.alpha", [0.0] * 6), [("robot", "dh")]),
    "unknown preset": (_with(TWO, "robot", "ur5"), [("robot",)]),
    "NaN position": (_with(TWO, "waypoints.0.position.x", float("nan")),
                     [("waypoints", 0, "position", "x")]),
    "string for a number": (_with(TWO, "waypoints.1.position.y", "0.2"),
                            [("waypoints", 1, "position", "y")]),
    "string sample_period": (_with(TWO, "sample_period", "0.004"), [("sample_period",)]),
    "boolean for a number": (_with(TWO, "branch.jump_threshold", True),
                             [("branch", "jump_threshold")]),
    "zero weight": (_with(TWO, "branch.weights", [0.0, 1, 1, 1, 1, 1]),
                    [("branch", "weights", 0)]),
    "zero velocity limit": (_with(TWO, "limits.velocity", [1, 1, 0, 1, 1, 1]),
                            [("limits", "velocity", 2)]),
    "no waypoints": (_with(TWO, "waypoints", []), [("waypoints",)]),
    "start outside the limits": (_with(TWO, "start.positions.0", -3.0),
                                 [("start", "positions", 0)]),
    "two faults at once": (_with(_with(TWO, "sample_period", 0.0), "layout", "rows"),
                           [("sample_period",), ("layout",)]),
    # The process fields (issue 11): blends, speeds, the tolerance about tool z, tool limits,
    # the start state.
    "process fields at their defaults' places": (_process_fields(), []),
    "start with zero velocities and accelerations": (
        _with(_with(TWO, "start.velocities", [0.0] * 6), "start.accelerations", [0.0] * 6), []),
    "waypoint 3 orientation_tolerance beyond pi": (
        _with(_five_points(), "waypoints.3.orientation_tolerance", {"about_tool_z": 3.5}),
        [("waypoints", 3, "orientation_tolerance", "about_tool_z")]),
    "waypoint 3 orientation_tolerance without about_tool_z": (
        _with(_five_points(), "waypoints.3.orientation_tolerance", {}),
        [("waypoints", 3, "orientation_tolerance", "about_tool_z")]),
    "negative blend_radius on waypoint 1": (_with(TWO, "waypoints.1.blend_radius", -0.001),
                                            [("waypoints", 1, "blend_radius")]),
    "blend_radius beyond 1 m": (_with(TWO, "blend_radius", 1.5), [("blend_radius",)]),
    "boolean blend_radius": (_with(TWO, "blend_radius", True), [("blend_radius",)]),
    "zero speed on waypoint 0": (_with(TWO, "waypoints.0.speed", 0.0),
                                 [("waypoints", 0, "speed")]),
    "string tool_limits.linear_speed": (_with(TWO, "tool_limits.linear_speed", "0.05"),
                                        [("tool_limits", "linear_speed")]),
    "tool_limits.jerk (no such limit)": (_with(TWO, "tool_limits.jerk", 1.0),
                                         [("tool_limits", "jerk")]),
    "start with 5 velocities": (_with(TWO, "start.velocities", [0.0] * 5),
                                [("start", "velocities")]),
    "start acceleration NaN": (_with(TWO, "start.accelerations", [0, 0, float("nan"), 0, 0, 0]),
                               [("start", "accelerations", 2)]),
}  # fmt: skip

def _unknown_key_everywhere() -> tuple[dict[str, Any], list[tuple[str | int, ...]]]:
    """An unknown key at every level of the document, in one document: each is reported."""
    doc = _with(TWO, "robot", ROBOT)
    doc = _with(doc, "orientation_tolerance", {"about_tool_z": 0.0})
    doc = _with(doc, "waypoints.1.orientation_tolerance", {"about_tool_z": 0.0})
    locs: list[tuple[str | int, ...]] = []
    for where in ("", "robot", "robot.dh", "robot.flange", "robot.limits", "start",
                  "waypoints.0", "waypoints.1.position", "waypoints.1.orientation",
                  "waypoints.1.orientation_tolerance", "orientation_tolerance", "tool_limits",
                  "interpolation", "branch", "limits"):  # fmt: skip
        path = f"{where}.colour" if where else "colour"
        doc = _with(doc, path, "red")
        locs.append(tuple(int(k) if k.isdigit() else k for k in path.split(".")))
    return doc, locs


DOCUMENTS["an unknown key at every level"] = _unknown_key_everywhere()


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    """The app with its real process pool (one worker), as tests/api/conftest.py makes it."""
    settings = Settings(workers=1, queue_limit=4, auth_token=None, cors_origins=[])
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        end = time.monotonic() + 120
        while c.get("/readyz").status_code != 200:
            assert time.monotonic() < end, "the worker pool did not become ready"
            time.sleep(0.1)
        yield c


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, str, Any]]:
    """Every document through ``python -m planner plan FILE -o OUT``, a few at a time:
    name -> (exit status, stderr, the trajectory written or None)."""
    tmp = tmp_path_factory.mktemp("requests")

    def run(item: tuple[int, str]) -> tuple[str, tuple[int, str, Any]]:
        i, name = item
        path, out = tmp / f"{i}.json", tmp / f"{i}.out.json"
        path.write_text(json.dumps(DOCUMENTS[name][0]))  # NaN is written as NaN
        proc = subprocess.run(
            [sys.executable, "-m", "planner", "plan", str(path), "-o", str(out)],
            cwd=ROOT, capture_output=True, text=True, timeout=300, check=False,
        )  # fmt: skip
        traj = json.loads(out.read_text()) if out.exists() else None
        return name, (proc.returncode, proc.stderr, traj)

    with ThreadPoolExecutor(4) as ex:
        return dict(ex.map(run, enumerate(DOCUMENTS)))


@pytest.mark.parametrize("name", list(DOCUMENTS))
def test_cli_and_http_agree(name: str, client: TestClient, cli_runs: dict) -> None:
    doc, expected = DOCUMENTS[name]
    status, stderr, traj = cli_runs[name]
    resp = client.post("/v1/plan", content=json.dumps(doc),
                       headers={"content-type": "application/json"})  # fmt: skip
    if not expected:
        assert status == 0, stderr
        assert resp.status_code == 200, resp.text
        body = resp.json()
        for key in ("time_from_start", "positions", "branches", "waypoint_times", "joint_names"):
            assert body[key] == traj[key], key  # the same trajectory, to the bit
        return
    assert status in (1, 2), f"the CLI accepted it: {stderr}"
    assert resp.status_code == 422, resp.text
    http = sorted((format_loc(tuple(e["loc"][1:])), e["type"]) for e in resp.json()["errors"])
    cli = sorted(_LINE.findall(stderr))
    assert all(e["loc"][0] == "body" for e in resp.json()["errors"])
    assert cli == http, stderr
    assert sorted(loc for loc, _ in http) == sorted(format_loc(loc) for loc in expected)
