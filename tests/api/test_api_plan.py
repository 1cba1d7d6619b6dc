"""The plan endpoint and the operational ones: success shapes, failures located, load limits."""

from __future__ import annotations

import copy
import math
import os
import signal
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest
from api_helpers import assert_problem, shipped_example
from fastapi.testclient import TestClient

import hiika
from api.examples import POSE_A, TWO_POINTS

JSON = "application/json"


def _plan(client: TestClient, doc: dict) -> dict:
    resp = client.post("/v1/plan", json=doc)
    assert resp.status_code == 200, resp.text
    assert resp.headers["content-type"].startswith(JSON)
    return resp.json()


def _derivative_bounds(t: np.ndarray, q: np.ndarray, order: int) -> np.ndarray:
    """|order-th derivative| seen by the positions alone: order! times the divided differences.

    By the mean value theorem for divided differences, ``order! q[t_i, ..., t_{i+order}]`` is
    the order-th derivative at some instant of the interval, or (where that derivative jumps,
    as the jerk does) an average of it with a positive kernel: never more than its largest
    magnitude. No value the planner reports is used. Shape (n - order, 6).
    """
    d = q
    for k in range(1, order + 1):
        d = (d[1:] - d[:-1]) / (t[k:] - t[:-k])[:, None]
    return np.abs(d) * math.factorial(order)


def _assert_within_limits(t: np.ndarray, q: np.ndarray, limits: dict) -> None:
    """The returned positions respect the position, velocity, acceleration and jerk limits."""
    lo, hi = np.array(limits["position"]).T
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    for order, name in ((1, "velocity"), (2, "acceleration"), (3, "jerk")):
        peak = _derivative_bounds(t, q, order).max(axis=0)
        # Rounding of the positions (~1e-16 rad) grows by at most 2^3 / (4 ms)^3: ~1e-7.
        assert np.all(peak <= np.array(limits[name]) * (1 + 1e-9) + 1e-6), (name, peak)


def _distance_to_polyline(p: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance of each point p (n, 3) from the polyline through vertices (m, 3), shape (n,) [m]."""
    a, b = vertices[:-1], vertices[1:]
    ab = b - a
    rel = p[:, None, :] - a[None]  # (n, m - 1, 3)
    u = np.clip(np.einsum("nmk,mk->nm", rel, ab) / np.einsum("mk,mk->m", ab, ab), 0.0, 1.0)
    nearest = a[None] + u[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - nearest, axis=-1).min(axis=1)


def test_plan_columns_cover_the_whole_path(client: TestClient) -> None:
    body = _plan(client, TWO_POINTS)
    assert body["layout"] == "columns"
    t = np.array(body["time_from_start"])
    q = np.array(body["positions"])
    assert q.shape == (len(t), 6)
    assert np.array(body["velocities"]).shape == q.shape == np.array(body["accelerations"]).shape
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    # The first sample is the start state; it starts and ends at rest.
    assert np.allclose(q[0], TWO_POINTS["start"]["positions"], atol=1e-9)
    assert np.allclose(body["velocities"][0], 0, atol=1e-9)
    assert np.allclose(body["velocities"][-1], 0, atol=1e-6)
    assert len(body["waypoint_times"]) == len(body["branches"]) == 2
    assert body["waypoint_times"][-1] == pytest.approx(t[-1], abs=1e-9)
    assert body["joint_names"] == [f"joint_{i}" for i in range(1, 7)]
    assert body["diagnostics"]["duration"] == pytest.approx(t[-1])
    _assert_within_limits(t, q, client.get("/v1/robots/paper-arm").json()["limits"])
    assert set(body["versions"]) == {"service", "hiika", "planner", "toppra", "ruckig"}


def test_plan_points_layout_matches_columns(client: TestClient) -> None:
    cols = _plan(client, TWO_POINTS)
    pts = _plan(client, {**TWO_POINTS, "layout": "points"})
    assert pts["layout"] == "points" and "positions" not in pts
    assert len(pts["points"]) == len(cols["time_from_start"])
    last = pts["points"][-1]
    assert set(last) == {"positions", "velocities", "accelerations", "time_from_start"}
    assert last["time_from_start"] == pytest.approx(cols["time_from_start"][-1])
    assert last["positions"] == pytest.approx(cols["positions"][-1])


def test_plan_the_papers_square(client: TestClient) -> None:
    """The tool stays within the default precision (1 mm) of the square's straight edges, by the
    forward kinematics of the returned positions; every limit holds on the returned positions."""
    doc = shipped_example(client, "square")
    body = _plan(client, doc)
    assert len(body["waypoint_times"]) == len(doc["waypoints"])
    t, q = np.array(body["time_from_start"]), np.array(body["positions"])
    _assert_within_limits(t, q, client.get("/v1/robots/paper-arm").json()["limits"])
    corners = np.array([[w["position"][k] for k in "xyz"] for w in doc["waypoints"]])
    on_path = t >= body["waypoint_times"][0]  # after an approach move, if any
    tool = hiika.forward_kinematics(hiika.load_robot("paper-arm"), q[on_path])[:, :3, 3]
    assert _distance_to_polyline(tool, corners).max() <= 1e-3


def test_unreachable_waypoint_is_located(client: TestClient) -> None:
    doc = copy.deepcopy(TWO_POINTS)
    far = {"position": {"x": 3.0, "y": 0.0, "z": 0.0}, "orientation": POSE_A["orientation"]}
    doc["waypoints"].append(far)
    body = assert_problem(client.post("/v1/plan", json=doc), 422, ["body", "waypoints", 2])
    assert "2" in body["detail"]


def test_start_outside_the_limits_is_located(client: TestClient) -> None:
    doc = copy.deepcopy(TWO_POINTS)
    doc["start"]["positions"][0] = -3.0  # joint 1 range is [0, 135] deg
    resp = client.post("/v1/plan", json=doc)
    body = assert_problem(resp, 422)
    assert body["errors"][0]["loc"][:2] == ["body", "start"]


def test_inline_robot_errors_name_the_robot_field(client: TestClient) -> None:
    arm = client.get("/v1/robots/paper-arm").json()
    doc = copy.deepcopy(TWO_POINTS)
    doc["robot"] = {"dh": {"a": [0.0] * 6, "alpha": [0.0] * 6, "d": [0.1] * 6},
                    "flange": {}, "limits": arm["limits"]}  # fmt: skip
    assert_problem(client.post("/v1/plan", json=doc), 422, ["body", "robot", "dh"])


def test_unknown_preset_is_located(client: TestClient) -> None:
    doc = {**TWO_POINTS, "robot": "ur5"}
    assert_problem(client.post("/v1/plan", json=doc), 422, ["body", "robot"])


@pytest.mark.parametrize(
    ("patch", "loc", "etype"),
    [
        ({"sample_period": 0.0}, ["body", "sample_period"], "greater_than_equal"),
        ({"sample_period": True}, ["body", "sample_period"], "float_type"),
        ({"layout": "rows"}, ["body", "layout"], "literal_error"),
        ({"deadline_s": -1}, ["body", "deadline_s"], "greater_than"),
        ({"limits": {"velocity_scale": 1.5}}, ["body", "limits", "velocity_scale"],
         "less_than_equal"),
        ({"limits": {"jerk": [1, 1, 1, 1, 1, 0]}}, ["body", "limits", "jerk", 5], "greater_than"),
        ({"branch": {"cost": "energy"}}, ["body", "branch", "cost"], "literal_error"),
        ({"waypoints": []}, ["body", "waypoints"], "too_short"),
        ({"start": {"positions": [0.0] * 5}}, ["body", "start", "positions"], "too_short"),
        ({"interpolation": {"densify": 1}}, ["body", "interpolation", "densify"], "bool_type"),
        ({"speed": 1}, ["body", "speed"], "extra_forbidden"),
    ],
)  # fmt: skip
def test_plan_validation_errors(client: TestClient, patch: dict, loc: list, etype: str) -> None:
    assert_problem(client.post("/v1/plan", json={**TWO_POINTS, **patch}), 422, loc, etype)


def test_quaternion_norm_in_plan(client: TestClient) -> None:
    doc = copy.deepcopy(TWO_POINTS)
    doc["waypoints"][1]["orientation"]["w"] += 0.01
    assert_problem(client.post("/v1/plan", json=doc), 422,
                   ["body", "waypoints", 1, "orientation"], "quaternion_norm")  # fmt: skip


def test_too_many_waypoints(client: TestClient) -> None:
    doc = {**TWO_POINTS, "waypoints": [POSE_A] * 121}
    assert_problem(client.post("/v1/plan", json=doc), 422, ["body", "waypoints"], "too_long")


def test_too_many_samples(client: TestClient) -> None:
    doc = {**TWO_POINTS, "sample_period": 0.001, "limits": {"velocity_scale": 0.002,
           "acceleration_scale": 0.002, "jerk_scale": 0.002}}  # fmt: skip
    assert_problem(client.post("/v1/plan", json=doc), 422, ["body", "sample_period"],
                   "too_many_samples")  # fmt: skip


def test_deadline_passed_is_504(client: TestClient) -> None:
    resp = client.post("/v1/plan", json={**TWO_POINTS, "deadline_s": 1e-9})
    assert_problem(resp, 504, ["body", "deadline_s"], "deadline_exceeded")


def _until(condition: Callable[[], bool], what: str) -> None:
    """Wait for an event (a hang guard, not a speed limit: the events take milliseconds)."""
    end = time.monotonic() + 60.0
    while not condition():
        assert time.monotonic() < end, f"still waiting for {what}"
        time.sleep(0.005)


def _in_flight(client: TestClient) -> int:
    return int(client.get("/readyz").json()["in_flight"])


def _rejected(client: TestClient) -> float:
    for line in client.get("/metrics").text.splitlines():
        if line.startswith("hiika_jobs_rejected_total "):
            return float(line.split()[1])
    raise AssertionError("no hiika_jobs_rejected_total in /metrics")


def test_a_full_pool_and_queue_answer_503_at_once_and_then_recover(client: TestClient) -> None:
    """Real jobs fill every slot (the workers and the queue); the next one is refused with 503
    and Retry-After while they are all still in flight; once they finish, plans are served.

    The workers are held with SIGSTOP while the slots fill, so that the jobs stay in flight
    however fast this machine plans (no sleep, no timing), then released with SIGCONT.
    """
    pool = client.app.state.pool  # type: ignore[attr-defined]
    _until(lambda: client.get("/readyz").status_code == 200, "a warm pool")
    workers, capacity = sorted(pool.warm_pids), pool.capacity
    assert len(workers) == pool.workers and capacity == pool.workers + 2  # queue_limit 2
    rejected = _rejected(client)

    def send(doc: dict, into: list) -> threading.Thread:
        thread = threading.Thread(target=lambda: into.append(client.post("/v1/plan", json=doc)))
        thread.start()
        return thread

    for pid in workers:
        os.kill(pid, signal.SIGSTOP)
    try:
        answers: list = []
        jobs = []
        for i in range(capacity):
            jobs.append(send(TWO_POINTS, answers))
            _until(lambda n=i + 1: _in_flight(client) == n, f"job {i + 1} to be admitted")
        extra: list = []
        probe = send(TWO_POINTS, extra)
        # Either it is refused (its thread ends) or it was admitted past the limit.
        _until(lambda: not probe.is_alive() or _in_flight(client) > capacity, "the extra job")
        assert _in_flight(client) == capacity, "a job past the queue limit was admitted"
        assert not answers, "a held job answered"
        body = assert_problem(extra[0], 503, ["server"], "saturated")
        assert int(extra[0].headers["retry-after"]) >= 1
        assert str(capacity) in body["detail"]
        ik = client.post("/v1/ik", json={"poses": [POSE_A]})
        assert_problem(ik, 503, ["server"], "saturated")
        # Refused while every admitted job is still in flight, none of them answered.
        assert _in_flight(client) == capacity and not answers
    finally:
        for pid in workers:
            os.kill(pid, signal.SIGCONT)
    for thread in jobs:
        thread.join()
    assert [r.status_code for r in answers] == [200] * capacity
    assert _in_flight(client) == 0
    assert _rejected(client) == rejected + 2
    assert client.post("/v1/plan", json=TWO_POINTS).status_code == 200


def test_health_ready_and_metrics(client: TestClient) -> None:
    assert client.get("/healthz").json() == {"status": "ok"}
    ready = client.get("/readyz")
    assert ready.status_code == 200
    assert ready.json()["workers_warm"] == ready.json()["workers"] == 2
    _plan(client, TWO_POINTS)
    resp = client.get("/metrics")
    assert resp.status_code == 200
    assert resp.headers["content-type"].startswith("text/plain")
    text = resp.text
    assert 'hiika_http_requests_total{method="POST",route="/v1/plan",status="200"}' in text
    assert 'hiika_plan_outcomes_total{outcome="ok"}' in text
    assert "hiika_plan_stage_seconds_bucket" in text


def test_readyz_is_503_while_starting(bare_client: TestClient) -> None:
    from api.metrics import Metrics
    from api.pool import WorkerPool

    bare_client.app.state.pool = WorkerPool(1, 0, 1, Metrics())  # type: ignore[attr-defined]
    assert_problem(bare_client.get("/readyz"), 503, ["server"], "starting")


@pytest.mark.parametrize("layout", ["columns", "points"])
def test_plan_body_is_the_response_model_of_the_trajectory(
    layout: str, bare_client: TestClient
) -> None:
    """The worker writes the samples straight from numpy: the body must be exactly the document
    the pydantic response model gives for the same trajectory (same values, same floats)."""
    import json
    import time

    from pydantic import TypeAdapter

    from api import worker
    from api.schemas import PlanRequest, PlanResponse
    from planner import parse_request, plan, trajectory_to_dict

    doc = PlanRequest.model_validate(shipped_example(bare_client, "square")).model_dump(
        mode="json", exclude_none=True
    )
    doc["layout"] = layout
    result = worker.run_plan(doc, 20.0, time.time(), 100_000)
    assert result.problem is None, result.log_detail
    adapter: TypeAdapter = TypeAdapter(PlanResponse)
    adapter.validate_json(result.body)  # the whole document, samples included
    args = parse_request({k: v for k, v in doc.items() if k not in ("layout", "deadline_s")})
    traj = plan(args.robot, args.waypoints, start=args.start, options=args.options,
                limits=args.limits, process=args.process)  # fmt: skip
    expected = {**trajectory_to_dict(traj, layout), "layout": layout,
                "versions": worker.versions()}  # fmt: skip
    expected = json.loads(adapter.dump_json(adapter.validate_python(expected)))
    got = json.loads(result.body)
    for d in (got, expected):
        d["diagnostics"].pop("stage_times")  # wall times differ between the two runs
    assert got == expected


def test_plan_body_refuses_samples_the_model_would_refuse() -> None:
    from api import worker

    t = np.array([0.0, 0.004])
    ok = np.zeros((2, 6))
    assert worker._check_samples(t, (ok, ok, ok)) == ""
    assert "negative" in worker._check_samples(np.array([0.0, -1e-3]), (ok, ok, ok))
    assert "shape" in worker._check_samples(t, (np.zeros((2, 5)), ok, ok))
    assert "shape" in worker._check_samples(np.zeros(0), (ok[:0], ok[:0], ok[:0]))
    bad = ok.copy()
    bad[1, 3] = np.nan
    assert "non-finite" in worker._check_samples(t, (ok, ok, bad))
