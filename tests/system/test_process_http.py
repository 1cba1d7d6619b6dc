"""The real service plans a process path (issue 11), and its JSON keeps the promises.

``python -m api`` on loopback. One request document holds every process field: blended corners
(a default radius and a waypoint's own), segment speeds, a free roll about the tool axis, tool
limits and a moving start, on the paper's square (its 4 corners and the start). The response is
judged twice:

* from its JSON alone: the first sample is the start state; the tool speed between consecutive
  samples, |FK(q_k+1) - FK(q_k)| / T, is a mean of the tool speed over the interval (mean value
  theorem), so it is within the larger limit of the two samples' segments times 1 + 1e-3 with
  no discretisation slack, and so is the rotation angle over T against the angular limit (the
  geodesic angle is at most the integral of the angular speed); ``tool_speed`` is FK's
  derivative along the returned velocities (central differences of FK along qd); the rolls
  are those of FK at the returned waypoint joints; the blend deviations are the sampled FK
  distance to the corner within the precision plus the speed limit times T / 2;
* by planning the same document in process: the same trajectory to 1e-12, and the full
  checker (``tests/process_checks.py``) on it, with the process read from the document here.

And the errors: a waypoint that no rotation within the tolerance reaches is a 422 located at
that waypoint; a tolerance of 4 rad is a 422 at its field.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from live_server import LiveServer, live_server

import hiika
from planner import parse_request, plan, trajectory_to_dict
from tests.planner.test_process_plan import (
    _fixed_line,
    _rng,
    _roll_gap,
    _rot_z,
    _square_corners,
)
from tests.process_checks import TOOL_LIMIT_FACTOR, check_process_plan
from tests.trajectory_checks import (
    PRECISION,
    PRECISION_ROTATION,
    WAYPOINT_POSITION_TOL,
    WAYPOINT_ROTATION_TOL,
    limits_of_request,
    pose_dict,
    waypoints_of_request,
)

pytestmark = pytest.mark.system

SAME = 1e-12  # the service's trajectory is the in-process one (the same code on the same input)
PERIOD = 0.004
TOOL = {"linear_speed": 0.1, "angular_speed": 1.0}
SPEEDS = [0.08, None, 0.05, 0.12, None]  # per waypoint: the segment that starts there
RADII = [None, None, 0.01, None, None]  # a waypoint's own radius; the default is 5 mm
DEFAULT_RADIUS = 0.005
TURN = 0.7  # rad about tool z, see _process_document


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    log = tmp_path_factory.mktemp("process-http") / "server.log"
    with live_server(log, HIIKA_WORKERS="1") as s:
        yield s


def _process_document() -> dict[str, Any]:
    """The combined request: square corners, blends, speeds, free roll, tool limits, moving
    start (from the first joint vector of today's plan, at 30 % / 20 % of the limits)."""
    robot = hiika.load_robot("paper-arm")
    W = _square_corners()
    q0 = plan(robot, W).waypoint_positions[0]
    # The request's orientation turned about tool z, away from the one the square can hold:
    # the free roll has to turn it back (the rolls in the response are not all 0).
    W = W @ _rot_z(TURN)
    v = 0.3 * robot.v_max * np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    a = 0.2 * robot.a_max * np.array([-1.0, -1.0, 1.0, 1.0, -1.0, 1.0])
    waypoints = []
    for T, speed, radius in zip(W, SPEEDS, RADII, strict=True):
        wp: dict[str, Any] = pose_dict(T)
        if speed is not None:
            wp["speed"] = speed
        if radius is not None:
            wp["blend_radius"] = radius
        waypoints.append(wp)
    return {
        "robot": "paper-arm",
        "waypoints": waypoints,
        "sample_period": PERIOD,
        "blend_radius": DEFAULT_RADIUS,
        "orientation_tolerance": {"about_tool_z": math.pi},
        "tool_limits": TOOL,
        "start": {"positions": q0.tolist(), "velocities": v.tolist(),
                  "accelerations": a.tolist()},
    }  # fmt: skip


def _process_of(doc: dict[str, Any]) -> dict[str, Any]:
    """The document's process per waypoint, read here (the README's rules: a waypoint's own
    value, else the top-level default; first and last exact; no speed: none)."""
    wps = doc["waypoints"]
    m = len(wps)
    radius = np.array([wp.get("blend_radius", doc.get("blend_radius", 0.0)) for wp in wps])
    radius[0] = radius[-1] = 0.0
    speed = np.array([wp.get("speed", math.inf) for wp in wps], dtype=float)
    default_tol = doc.get("orientation_tolerance", {}).get("about_tool_z", 0.0)
    tol = np.array([wp.get("orientation_tolerance", {}).get("about_tool_z", default_tol)
                    for wp in wps], dtype=float)  # fmt: skip
    st = doc["start"]
    start = tuple(np.array(st.get(k, [0.0] * 6), dtype=float)
                  for k in ("positions", "velocities", "accelerations"))  # fmt: skip
    assert radius.shape == speed.shape == tol.shape == (m,)
    return {"blend_radius": radius, "speed": speed, "roll_tolerance": tol,
            "tool_limits": dict(doc.get("tool_limits", {})), "start": start}  # fmt: skip


@pytest.fixture(scope="module")
def answered(server: LiveServer) -> tuple[dict[str, Any], dict[str, Any]]:
    doc = _process_document()
    resp = httpx.post(f"{server.base}/v1/plan", json=doc, timeout=120)
    assert resp.status_code == 200, resp.text
    return doc, resp.json()


def _rotz_angle(R_nominal: np.ndarray, R_actual: np.ndarray) -> np.ndarray:
    rel = np.einsum("kji,kjl->kil", R_nominal, R_actual)
    return np.arctan2(rel[:, 1, 0] - rel[:, 0, 1], rel[:, 0, 0] + rel[:, 1, 1])


def test_the_response_keeps_the_process_promises(
    answered: tuple[dict[str, Any], dict[str, Any]],
) -> None:
    doc, body = answered
    robot = hiika.load_robot("paper-arm")
    W = waypoints_of_request(doc)
    p = _process_of(doc)
    m = W.shape[0]
    t = np.asarray(body["time_from_start"])
    q, qd, qdd = (np.asarray(body[k]) for k in ("positions", "velocities", "accelerations"))
    wt = np.asarray(body["waypoint_times"])
    # The first sample is the moving start state.
    q_s, v_s, a_s = p["start"]
    np.testing.assert_array_equal(q[0], q_s)
    np.testing.assert_allclose(qd[0], v_s, rtol=0, atol=SAME)
    np.testing.assert_allclose(qdd[0], a_s, rtol=0, atol=SAME)
    assert wt[0] > 0.0  # a moving start: an approach first

    # Tool speed between samples: a mean of the speed, within the limits of both ends.
    T = hiika.forward_kinematics(robot, q)
    seg = np.clip(np.searchsorted(wt, t, side="right") - 1, 0, m - 2)
    v_lim = np.minimum(p["speed"][seg], TOOL["linear_speed"])
    on = np.flatnonzero(t[:-1] >= wt[0])
    chord = np.linalg.norm(T[on + 1, :3, 3] - T[on, :3, 3], axis=1) / np.diff(t)[on]
    allowed = np.maximum(v_lim[on], v_lim[on + 1]) * TOOL_LIMIT_FACTOR
    k = int(np.argmax(chord / allowed))
    assert np.all(chord <= allowed), f"{chord[k]:.6g} m/s at t = {t[on][k]:.4f} s"
    assert chord.max() > 0.9 * TOOL["linear_speed"]  # the limits bind: not a trivial check
    rel = np.einsum("kji,kjl->kil", T[on, :3, :3], T[on + 1, :3, :3])
    angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0))
    assert np.all(angle / np.diff(t)[on] <= TOOL["angular_speed"] * TOOL_LIMIT_FACTOR)

    # tool_speed: FK's derivative along the returned velocities at each sample.
    speed = np.asarray(body["tool_speed"])
    assert speed.shape == t.shape
    eps = 1e-6
    ahead = hiika.forward_kinematics(robot, q + eps * qd)[:, :3, 3]
    behind = hiika.forward_kinematics(robot, q - eps * qd)[:, :3, 3]
    np.testing.assert_allclose(speed, np.linalg.norm(ahead - behind, axis=1) / (2 * eps),
                               rtol=1e-6, atol=1e-9)  # fmt: skip

    # The rolls: FK of the returned waypoint joints against the request, at exact waypoints.
    wq = np.asarray(body["waypoint_positions"])
    Tw = hiika.forward_kinematics(robot, wq)
    rolls = np.asarray(body["waypoint_rotations"])
    assert rolls.shape == (m,)
    exact = p["blend_radius"] == 0.0
    measured = _rotz_angle(W[:, :3, :3], Tw[:, :3, :3])
    gap = np.abs(np.angle(np.exp(1j * (measured - rolls))))
    assert np.all(gap[exact] <= WAYPOINT_ROTATION_TOL), (measured, rolls)
    assert np.abs(measured[exact]).min() > 0.1  # the turned request needs a roll
    assert np.all(np.linalg.norm(Tw[exact, :3, 3] - W[exact, :3, 3], axis=1)
                  <= WAYPOINT_POSITION_TOL)  # fmt: skip

    # The blend deviations: the sampled FK distance to the corner, which exceeds the
    # trajectory's closest one by at most the speed times T / 2; the trajectory is within the
    # precision of the planned path, whose distance is the one reported.
    dev = np.asarray(body["blend_deviations"])
    assert dev.shape == (m,) and dev[0] == 0.0 and dev[-1] == 0.0
    for i in np.flatnonzero(~exact):
        d = np.linalg.norm(T[:, :3, 3] - W[i, :3, 3], axis=1)
        near = max(v_lim[i - 1], v_lim[i]) * TOOL_LIMIT_FACTOR * PERIOD / 2
        assert dev[i] - PRECISION <= d.min() <= dev[i] + PRECISION + near, (i, dev[i], d.min())
        assert 0.0 < dev[i] <= p["blend_radius"][i]

    diag = body["diagnostics"]
    assert [s["segment"] for s in diag["segment_speeds"]] == list(range(m - 1))
    assert [b["waypoint"] for b in diag["blends"]] == [1, 2, 3]
    assert [b["requested"] for b in diag["blends"]] == [DEFAULT_RADIUS, 0.01, DEFAULT_RADIUS]
    assert {k: v for k, v in diag["tool_limits"].items() if v is not None} == TOOL


def test_the_service_plans_what_plan_plans_and_it_keeps_every_promise(
    answered: tuple[dict[str, Any], dict[str, Any]],
) -> None:
    doc, body = answered
    args = parse_request(doc)
    traj = plan(args.robot, args.waypoints, start=args.start, options=args.options,
                limits=args.limits, process=args.process)  # fmt: skip
    # The response is the in-process plan's document (times written in whole nanoseconds).
    mine_doc = trajectory_to_dict(traj)
    assert np.max(np.abs(np.asarray(mine_doc["time_from_start"]) - traj.times)) <= 0.5e-9
    for key, mine in (("time_from_start", mine_doc["time_from_start"]),
                      ("positions", traj.positions), ("velocities", traj.velocities),
                      ("accelerations", traj.accelerations),
                      ("waypoint_times", mine_doc["waypoint_times"]),
                      ("tool_speed", traj.tool_speeds),
                      ("waypoint_rotations", traj.waypoint_rolls),
                      ("blend_deviations", traj.blend_deviations)):  # fmt: skip
        theirs = np.asarray(body[key])
        assert theirs.shape == np.shape(mine), key
        np.testing.assert_allclose(theirs, mine, rtol=0, atol=SAME, err_msg=key)
    p = _process_of(doc)
    F = check_process_plan(
        args.robot, waypoints_of_request(doc), traj, limits_of_request(args.robot, doc),
        sample_period=doc["sample_period"], precision=PRECISION,
        precision_rotation=PRECISION_ROTATION, **p,
    )  # fmt: skip
    F.raise_failures()


def _problem(resp: httpx.Response) -> dict[str, Any]:
    assert resp.status_code == 422, resp.text
    body: dict[str, Any] = resp.json()
    assert body["errors"], body
    return body


def test_unreachable_with_the_tolerance_is_located(server: LiveServer) -> None:
    """Waypoint 2: waypoint 1 turned in place about tool z by a roll no rotation within +-10 deg
    undoes (found by a seeded search with hiika's IK)."""
    robot = hiika.load_robot("paper-arm")
    rng = _rng("http-unreachable-roll")
    tol = math.radians(10.0)
    for _ in range(50):
        _, W = _fixed_line(robot, rng, 0.15)
        beta = _roll_gap(robot, W[1], tol)
        if beta is not None:
            break
    else:
        pytest.fail("no waypoint with a gap in its reachable rolls")
    poses = [W[0], W[1], W[1] @ _rot_z(beta)]
    doc = {"robot": "paper-arm", "waypoints": [pose_dict(T) for T in poses],
           "orientation_tolerance": {"about_tool_z": tol}}  # fmt: skip
    body = _problem(httpx.post(f"{server.base}/v1/plan", json=doc, timeout=60))
    locs = [e["loc"] for e in body["errors"]]
    assert ["body", "waypoints", 2] in locs, body
    assert "waypoint 2" in body["detail"] and "rotation about the tool z axis" in body["detail"]


def test_a_tolerance_beyond_pi_is_located(server: LiveServer) -> None:
    doc = _process_document()
    doc["waypoints"][3]["orientation_tolerance"] = {"about_tool_z": 4.0}
    body = _problem(httpx.post(f"{server.base}/v1/plan", json=doc, timeout=60))
    locs = [e["loc"] for e in body["errors"]]
    assert ["body", "waypoints", 3, "orientation_tolerance", "about_tool_z"] in locs, body
