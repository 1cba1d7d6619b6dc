"""The real service plans seeded random paths, and its JSON keeps every planning promise.

``python -m api`` on loopback; each request is a seeded random reachable path (lines, arcs,
polylines, a rotation in place) for a preset arm or an inline one (``tests/arms.py``), with and
without a start off the path, scaled and overridden limits, a tighter precision, a request's own
joint names, and the three layouts (columns, points, ros) rotated over the cases.
The response is judged from its JSON alone by ``tests/trajectory_checks.check_document``: no
evaluator here, so the limits are checked at the samples and as exact mean values between them,
the returned velocities and accelerations against the positions by quadrature rules with their
error bounds at the known sample period, the waypoints by FK of the returned joint vectors and by
Taylor steps from the nearest sample, the path by FK of every sample; in the ros layout also the
message's form (header, ``{sec, nanosec}`` times, empty efforts, joint names).
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import numpy as np
import pytest
from live_server import LiveServer, live_server

import hiika
from tests.arms import arm_dict
from tests.trajectory_checks import (
    PRECISION,
    PRECISION_ROTATION,
    check_document,
    draw_path,
    limits_of_request,
    pose_dict,
    waypoints_of_request,
)

pytestmark = pytest.mark.system

ATTEMPTS = 3  # draws per case; a draw the service refuses (422, with the reason) is replaced


@dataclass(frozen=True)
class Case:
    arm: str
    inline: bool  # the arm sent inline (else by preset name)
    kind: str
    layout: str
    start: bool = False
    scaled: bool = False
    override: bool = False
    tight: bool = False
    period: float = 0.004
    names: bool = False  # the request names its joints

    @property
    def id(self) -> str:
        flags = [k for k in ("start", "scaled", "override", "tight", "names") if getattr(self, k)]
        how = "inline" if self.inline else "preset"
        return "-".join([self.arm, how, self.kind, self.layout, *flags])


CASES = [
    Case("paper-arm", False, "polyline", "columns", start=True),
    Case("paper-arm", False, "arc", "ros", scaled=True, period=0.002, names=True),
    Case("ceiling-short", True, "polyline-spin", "points", start=True, override=True),
    Case("long-wide", True, "line", "ros", scaled=True, tight=True, period=0.008),
    Case("offset-base-tool", True, "arc", "points", start=True, scaled=True, names=True),
]
#: The joint names of the cases that name them (as a controller's: not the arms' own).
NAMES = ["base_yaw", "shoulder", "elbow", "forearm_roll", "wrist_pitch", "flange_roll"]
LAYOUTS = ("columns", "points", "ros")


def inline_arm(name: str) -> dict[str, Any]:
    """A test arm in the API's inline layout (radians; ``api/schemas.py`` RobotModel)."""
    d = arm_dict(name)
    dh, fl = d["dh"], d["flange"]
    out: dict[str, Any] = {
        "name": name,
        "dh": {"a": dh["a"], "alpha": np.deg2rad(dh["alpha_deg"]).tolist(), "d": dh["d"],
               "theta_offset": dh.get("theta_offset", [0.0] * 6)},
        "flange": {"a": fl["a"], "alpha": float(np.deg2rad(fl["alpha_deg"])), "d": fl["d"],
                   "theta": float(np.deg2rad(fl["theta_deg"]))},
        "limits": d["limits"],
    }  # fmt: skip
    for key in ("T_world_base", "T_flange_tool"):
        if key in d:
            out[key] = d[key]
    return out


def request_of(case: Case, attempt: int) -> tuple[dict[str, Any], hiika.Robot]:
    """Draw ``attempt`` of a case: the request document and the arm it names."""
    spec: Any = inline_arm(case.arm) if case.inline else case.arm
    robot = hiika.robot_from_dict(spec) if case.inline else hiika.load_robot(case.arm)
    rng = np.random.default_rng([zlib.crc32(case.id.encode()), attempt])
    q0, W = draw_path(rng, robot, case.kind)
    doc: dict[str, Any] = {
        "robot": spec,
        "waypoints": [pose_dict(T) for T in W],
        "sample_period": case.period,
        "layout": case.layout,
    }
    if case.start:
        start = np.clip(q0 + rng.uniform(-0.4, 0.4, 6), robot.q_min, robot.q_max)
        doc["start"] = {"positions": start.tolist()}
    limits: dict[str, Any] = {}
    if case.scaled:
        vs, as_, js = rng.uniform(0.3, 0.9, 3)
        limits.update(velocity_scale=vs, acceleration_scale=as_, jerk_scale=js)
    if case.override:
        limits["velocity"] = (robot.v_max * rng.uniform(0.4, 1.0, 6)).tolist()
    if limits:
        doc["limits"] = {k: (float(v) if np.isscalar(v) else v) for k, v in limits.items()}
    if case.tight:
        doc["interpolation"] = {"precision": 5e-4, "precision_rotation": 5e-3}
    if case.names:
        doc["joint_names"] = NAMES
    return doc, robot


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    log = tmp_path_factory.mktemp("plan-properties") / "server.log"
    with live_server(log, HIIKA_WORKERS="1") as s:  # one request at a time
        yield s


@pytest.fixture(scope="module")
def answered(server: LiveServer) -> dict[str, Any]:
    """Per case: (request, arm, response body) of its first draw the service plans, and the
    refusals (status 422) met on the way."""
    out: dict[str, Any] = {}
    with httpx.Client(base_url=server.base, timeout=60) as client:
        for case in CASES:
            refusals = []
            for attempt in range(ATTEMPTS):
                doc, robot = request_of(case, attempt)
                resp = client.post("/v1/plan", json=doc)
                if resp.status_code == 422:
                    refusals.append(resp.json())
                    continue
                assert resp.status_code == 200, resp.text
                out[case.id] = (doc, robot, resp.json(), refusals)
                break
            else:
                out[case.id] = (None, None, None, refusals)
    return out


def _check(doc: dict[str, Any], robot: hiika.Robot, body: dict[str, Any]) -> Any:
    interp = doc.get("interpolation", {})
    start = doc.get("start", {}).get("positions")
    return check_document(
        robot,
        waypoints_of_request(doc),
        body,
        limits_of_request(robot, doc),
        sample_period=doc["sample_period"],
        start=None if start is None else np.array(start),
        precision=interp.get("precision", PRECISION),
        precision_rotation=interp.get("precision_rotation", PRECISION_ROTATION),
        layout=doc["layout"],
        joint_names=doc.get("joint_names"),
    )


def _samples(body: dict[str, Any]) -> dict[str, Any]:
    """Times [ns] and the (n, 6) sample arrays of a response, whatever its layout."""
    if "trajectory" in body:
        pts = body["trajectory"]["points"]
        ns = [p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"] for p in pts]
    elif "points" in body:
        pts = body["points"]
        ns = [round(p["time_from_start"] * 1e9) for p in pts]
    else:
        return {"ns": [round(t * 1e9) for t in body["time_from_start"]],
                **{k: body[k] for k in ("positions", "velocities", "accelerations")}}  # fmt: skip
    return {"ns": ns, **{k: [p[k] for p in pts] for k in ("positions", "velocities",
                                                          "accelerations")}}  # fmt: skip


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_the_services_plan_keeps_every_promise(answered: dict[str, Any], case: Case) -> None:
    doc, robot, body, refusals = answered[case.id]
    assert body is not None, f"every draw of {case.id} was refused: {refusals}"
    assert body["layout"] == case.layout
    assert body["joint_names"] == (NAMES if case.names else list(robot.joint_names))
    findings = _check(doc, robot, body)
    findings.raise_failures()
    # The reported diagnostics agree with the independent values on the same samples.
    diag = body["diagnostics"]
    for name in ("velocity", "acceleration"):
        np.testing.assert_allclose(diag["utilisation"][name], findings.sampled_peak[name],
                                   rtol=1e-12, atol=1e-15)  # fmt: skip
    assert diag["max_deviation_position"] >= findings.sampled_deviation_position - 1e-12
    assert diag["max_deviation_rotation"] >= findings.sampled_deviation_rotation - 1e-8
    if case.start:
        assert body["waypoint_times"][0] > 0 and body["start"] == doc["start"]["positions"]


def test_refusals_are_few_and_name_the_waypoint(answered: dict[str, Any]) -> None:
    refusals = [r for *_, rs in answered.values() for r in rs]
    assert len(refusals) <= len(CASES) // 2, refusals
    for problem in refusals:
        locs = [e["loc"] for e in problem["errors"]]
        assert any(loc[:2] == ["body", "waypoints"] and len(loc) == 3 for loc in locs), problem


def test_every_layout_carries_the_same_samples(server: LiveServer,
                                               answered: dict[str, Any]) -> None:  # fmt: skip
    """The same request in the other two layouts: the same trajectory, checked again."""
    case = CASES[2]
    doc, robot, body, _ = answered[case.id]
    assert body is not None
    for layout in LAYOUTS:
        if layout == case.layout:
            continue
        other = {**doc, "layout": layout}
        resp = httpx.post(f"{server.base}/v1/plan", json=other, timeout=60)
        assert resp.status_code == 200, resp.text
        twin = resp.json()
        _check(other, robot, twin).raise_failures()
        assert _samples(twin) == _samples(body), layout
        assert twin["waypoint_times"] == body["waypoint_times"], layout


def test_a_broken_response_is_caught(answered: dict[str, Any]) -> None:
    """The JSON-level checks can fail: the same body with velocities 1 % off, or waypoint times
    one sample late, breaks their promises."""
    doc, robot, body, _ = answered[CASES[0].id]
    assert body is not None
    assert not _check(doc, robot, body).failures  # a sound response to start from
    fast = {**body, "velocities": (np.array(body["velocities"]) * 1.01).tolist()}
    assert _check(doc, robot, fast).broken("derivatives")
    late = {**body, "waypoint_times": [min(t + doc["sample_period"], body["time_from_start"][-1])
                                       for t in body["waypoint_times"]]}  # fmt: skip
    assert _check(doc, robot, late).broken("waypoints")


def _with_points(body: dict[str, Any], change: Any) -> dict[str, Any]:
    """A copy of a ros-layout body with ``change(point)`` applied to each of its points."""
    msg = body["trajectory"]
    return {**body, "trajectory": {**msg, "points": [change(dict(p)) for p in msg["points"]]}}


def test_a_broken_ros_response_is_caught(answered: dict[str, Any]) -> None:
    """The ros layout's checks can fail too: velocities 1 % off, a time in float seconds, a
    nanosecond field of a whole second, efforts, a header stamped, the wrong names."""
    case = next(c for c in CASES if c.layout == "ros")
    doc, robot, body, _ = answered[case.id]
    assert body is not None
    assert not _check(doc, robot, body).failures  # a sound response to start from
    fast = _with_points(body, lambda p: {**p, "velocities": [x * 1.01 for x in p["velocities"]]})
    assert _check(doc, robot, fast).broken("derivatives")
    for broken in (
        _with_points(body, lambda p: {**p, "time_from_start": p["time_from_start"]["sec"]
                                      + p["time_from_start"]["nanosec"] / 1e9}),
        _with_points(body, lambda p: {**p, "time_from_start": {  # the same time, denormal
            "sec": p["time_from_start"]["sec"] - 1,
            "nanosec": p["time_from_start"]["nanosec"] + 10**9}}),
        _with_points(body, lambda p: {**p, "effort": [0.0] * 6}),
        {**body, "trajectory": {**body["trajectory"], "header": {
            "stamp": {"sec": 1, "nanosec": 0}, "frame_id": ""}}},
        {**body, "trajectory": {**body["trajectory"], "joint_names": NAMES[::-1]}},
        {**body, "joint_names": [f"joint_{i}" for i in range(1, 7)]},
    ):  # fmt: skip
        assert _check(doc, robot, broken).broken("samples")
