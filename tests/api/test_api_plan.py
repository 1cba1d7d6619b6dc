"""The plan endpoint and the operational ones: success shapes, failures located, load limits."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from api_helpers import assert_problem
from fastapi.testclient import TestClient

from api.examples import POSE_A, TWO_POINTS, square

JSON = "application/json"


def _plan(client: TestClient, doc: dict) -> dict:
    resp = client.post("/v1/plan", json=doc)
    assert resp.status_code == 200, resp.text
    assert resp.headers["content-type"].startswith(JSON)
    return resp.json()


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
    d = body["diagnostics"]
    assert d["duration"] == pytest.approx(t[-1])
    assert max(d["utilisation"]["velocity"]) <= 1.0 + 1e-6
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


@pytest.mark.skipif(square() is None, reason="examples/square.json is not in the tree yet")
def test_plan_the_papers_square(client: TestClient) -> None:
    doc = square()
    assert doc is not None
    body = _plan(client, doc)
    assert len(body["waypoint_times"]) == len(doc["waypoints"])
    assert body["diagnostics"]["max_deviation_position"] < 1e-3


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


def test_saturated_service_answers_503_at_once(client: TestClient) -> None:
    pool = client.app.state.pool  # type: ignore[attr-defined]
    saved = pool.in_flight
    pool.in_flight = pool.capacity
    try:
        resp = client.post("/v1/plan", json=TWO_POINTS)
        assert_problem(resp, 503, ["server"], "saturated")
        assert int(resp.headers["retry-after"]) >= 1
        assert_problem(client.post("/v1/ik", json={"poses": [POSE_A]}), 503)
    finally:
        pool.in_flight = saved
    assert client.get("/healthz").status_code == 200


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
def test_plan_body_is_the_response_model_of_the_trajectory(layout: str) -> None:
    """The worker writes the samples straight from numpy: the body must be exactly the document
    the pydantic response model gives for the same trajectory (same values, same floats)."""
    import json
    import time

    from pydantic import TypeAdapter

    from api import worker
    from api.schemas import PlanRequest, PlanResponse
    from planner import parse_request, plan, trajectory_to_dict

    doc = PlanRequest.model_validate(square() or TWO_POINTS).model_dump(
        mode="json", exclude_none=True
    )
    doc["layout"] = layout
    result = worker.run_plan(doc, 20.0, time.time(), 100_000)
    assert result.problem is None, result.log_detail
    adapter: TypeAdapter = TypeAdapter(PlanResponse)
    adapter.validate_json(result.body)  # the whole document, samples included
    args = parse_request({k: v for k, v in doc.items() if k not in ("layout", "deadline_s")})
    traj = plan(args.robot, args.waypoints, start=args.start, options=args.options,
                limits=args.limits)  # fmt: skip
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
