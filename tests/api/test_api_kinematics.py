"""Robots, FK and IK through the test client: statuses, media types, values, error locations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from api_helpers import assert_problem
from fastapi.testclient import TestClient

from api.examples import POSE_A, POSE_B, Q_A, Q_B

JSON = "application/json"


def test_robots_lists_the_paper_arm_with_its_tables(client: TestClient) -> None:
    resp = client.get("/v1/robots")
    assert resp.status_code == 200
    assert resp.headers["content-type"].startswith(JSON)
    robots = {r["name"]: r for r in resp.json()["robots"]}
    arm = robots["paper-arm"]
    assert arm["dh"]["d"] == pytest.approx([0.0, 0.0, 0.2551, 0.0, 0.2828, 0.0])
    assert len(arm["limits"]["position"]) == 6
    assert arm["limits"]["position"][1] == pytest.approx([math.pi / 2, math.pi])
    assert len(arm["T_world_base"]) == 4


def test_the_presets_are_written_without_negative_zeros(client: TestClient) -> None:
    # T_6_flange of the paper arm is RotX(pi/2) RotZ(pi) ...: computed, it holds -0.0 entries.
    text = client.get("/v1/robots").text
    assert "-0.0," not in text and "-0.0]" not in text


def test_one_robot_and_an_unknown_one(client: TestClient) -> None:
    resp = client.get("/v1/robots/paper-arm")
    assert resp.status_code == 200
    assert resp.json()["name"] == "paper-arm"
    body = assert_problem(client.get("/v1/robots/nope"), 404, ["path", "name"], "unknown_robot")
    assert "paper-arm" in body["detail"]


def test_fk_reproduces_the_example_poses(client: TestClient) -> None:
    resp = client.post("/v1/fk", json={"robot": "paper-arm", "positions": [Q_A, Q_B]})
    assert resp.status_code == 200, resp.text
    assert resp.headers["content-type"].startswith(JSON)
    poses = resp.json()["poses"]
    for got, want in zip(poses, [POSE_A, POSE_B], strict=True):
        for part in ("position", "orientation"):
            for k, v in want[part].items():
                assert got[part][k] == pytest.approx(v, abs=2e-6)


def test_fk_accepts_an_inline_robot(client: TestClient) -> None:
    arm = client.get("/v1/robots/paper-arm").json()
    inline = {
        "name": "copy",
        "dh": {k: arm["dh"][k] for k in ("a", "alpha", "d", "theta_offset")},
        "flange": {"a": 0.1415, "alpha": math.pi / 2, "d": 0.0, "theta": math.pi},
        "limits": arm["limits"],
    }
    resp = client.post("/v1/fk", json={"robot": inline, "positions": [Q_A]})
    assert resp.status_code == 200, resp.text
    assert resp.json()["robot"] == "copy"
    assert resp.json()["poses"][0]["position"]["x"] == pytest.approx(
        POSE_A["position"]["x"], abs=2e-6
    )


def test_fk_inline_robot_outside_the_family_names_the_field(client: TestClient) -> None:
    arm = client.get("/v1/robots/paper-arm").json()
    inline = {
        "dh": {"a": [0.0] * 6, "alpha": [0.0] * 6, "d": [0.1] * 6},
        "flange": {},
        "limits": arm["limits"],
    }
    assert_problem(client.post("/v1/fk", json={"robot": inline, "positions": [Q_A]}), 422,
                   ["body", "robot", "dh"], "invalid_robot")  # fmt: skip


@pytest.mark.parametrize(
    ("positions", "loc", "etype"),
    [
        ([[0.0] * 5], ["body", "positions", 0], "too_short"),
        ([[0.0] * 7], ["body", "positions", 0], "too_long"),
        ([[0.0] * 5 + [False]], ["body", "positions", 0, 5], "float_type"),
        ([[0.0] * 5 + ["1.0"]], ["body", "positions", 0, 5], "float_type"),
        ([], ["body", "positions"], "too_short"),
        ([[1e308] + [0.0] * 5], ["body", "positions", 0, 0], "less_than_equal"),
        ([[0.0] * 3 + [-1000.5, 0.0, 0.0]], ["body", "positions", 0, 3], "greater_than_equal"),
    ],
)
def test_fk_rejects_bad_joint_vectors(
    client: TestClient, positions: list, loc: list, etype: str
) -> None:
    resp = client.post("/v1/fk", json={"positions": positions})
    assert_problem(resp, 422, loc, etype)


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_rejected(client: TestClient, literal: str) -> None:
    raw = '{"positions": [[0, 0, 0, 0, 0, ' + literal + "]]}"
    resp = client.post("/v1/fk", content=raw, headers={"content-type": JSON})
    assert_problem(resp, 422, ["body", "positions", 0, 5], "finite_number")


def test_unknown_fields_are_rejected(client: TestClient) -> None:
    resp = client.post("/v1/fk", json={"positions": [Q_A], "degrees": True})
    assert_problem(resp, 422, ["body", "degrees"], "extra_forbidden")


def test_too_many_joint_vectors(client: TestClient) -> None:
    resp = client.post("/v1/fk", json={"positions": [Q_A] * 101})
    assert_problem(resp, 422, ["body", "positions"], "too_long")


def test_ik_finds_the_configuration_the_pose_came_from(client: TestClient) -> None:
    resp = client.post("/v1/ik", json={"poses": [POSE_A, POSE_B]})
    assert resp.status_code == 200, resp.text
    assert resp.headers["content-type"].startswith(JSON)
    body = resp.json()
    assert body["method"] == "hiika"
    for res, q in zip(body["results"], [Q_A, Q_B], strict=True):
        assert res["n_solutions"] == len(res["solutions"]) >= 1
        assert res["reason"] == ""
        dist = [np.abs(np.subtract(s["positions"], q)).max() for s in res["solutions"]]
        best = res["solutions"][int(np.argmin(dist))]
        assert min(dist) < 1e-4
        assert best["within_limits"] is True
        assert best["position_error"] < 1e-6
        assert 0 <= best["slot"] <= 7
        assert set(best["singular"]) <= {"shoulder", "elbow", "wrist"}


@pytest.mark.parametrize("method", ["hiika", "paper", "analytic"])
def test_ik_methods_agree_on_the_example(client: TestClient, method: str) -> None:
    resp = client.post("/v1/ik", json={"poses": [POSE_A], "method": method, "seed": Q_A})
    assert resp.status_code == 200, resp.text
    sols = resp.json()["results"][0]["solutions"]
    # The paper's method stops at its own tolerance; the exact solvers reach machine precision.
    tol = 1e-2 if method == "paper" else 1e-4
    assert min(np.abs(np.subtract(s["positions"], Q_A)).max() for s in sols) < tol


def test_ik_unreachable_pose_gives_a_reason(client: TestClient) -> None:
    far = {"position": {"x": 5.0, "y": 0.0, "z": 0.0}, "orientation": POSE_A["orientation"]}
    resp = client.post("/v1/ik", json={"poses": [POSE_A, far]})
    assert resp.status_code == 200, resp.text
    res = resp.json()["results"][1]
    assert res["solutions"] == [] and res["n_solutions"] == 0
    assert res["reason"]


@pytest.mark.parametrize("w", [0.9, 1.01, 0.0])
def test_ik_rejects_a_non_unit_quaternion(client: TestClient, w: float) -> None:
    pose = {"position": {"x": 0.3, "y": 0.0, "z": 0.2}, "orientation": {"w": w, "x": 0.0,
            "y": 0.0, "z": 0.0}}  # fmt: skip
    assert_problem(client.post("/v1/ik", json={"poses": [POSE_A, pose]}), 422,
                   ["body", "poses", 1, "orientation"], "quaternion_norm")  # fmt: skip


def test_ik_accepts_a_quaternion_within_tolerance(client: TestClient) -> None:
    o = POSE_A["orientation"]
    pose = {**POSE_A, "orientation": {k: v * 1.0009 for k, v in o.items()}}
    assert client.post("/v1/ik", json={"poses": [pose]}).status_code == 200


def test_ik_rejects_bare_arrays_and_unknown_methods(client: TestClient) -> None:
    resp = client.post("/v1/ik", json={"poses": [[0.3, 0, 0.2, 1, 0, 0, 0]]})
    assert_problem(resp, 422, ["body", "poses", 0], "model_attributes_type")
    resp = client.post("/v1/ik", json={"poses": [POSE_A], "method": "newton"})
    assert_problem(resp, 422, ["body", "method"], "literal_error")


def test_ik_missing_field(client: TestClient) -> None:
    pose = {"position": {"x": 0.3, "y": 0.0}, "orientation": POSE_A["orientation"]}
    assert_problem(client.post("/v1/ik", json={"poses": [pose]}), 422,
                   ["body", "poses", 0, "position", "z"], "missing")  # fmt: skip


def test_a_preset_as_an_inline_model_plans_as_the_preset(client: TestClient) -> None:
    model = client.get("/v1/robots/paper-arm").json()["model"]
    square = client.get("/v1/examples/square").json()
    by_name = client.post("/v1/plan", json=square)
    inline = client.post("/v1/plan", json={**square, "robot": model})
    assert by_name.status_code == inline.status_code == 200, inline.text
    a, b = by_name.json(), inline.json()
    assert a["joint_names"] == b["joint_names"]
    assert np.array_equal(a["positions"], b["positions"])
    assert a["time_from_start"] == b["time_from_start"]
