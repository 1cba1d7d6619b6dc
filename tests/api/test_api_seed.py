"""The IK seed over HTTP: refused by the schema beyond +-1e3 rad or non-finite, naming the
joint; within the bound, it never changes which solutions are within the limits."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from api_helpers import assert_problem
from fastapi.testclient import TestClient

import hiika
from api.schemas import SEED_BOUND

JSON = "application/json"
ROOT = Path(__file__).resolve().parents[2]
#: The README's tolerance of a joint on its limit [rad].
LIMIT_TOL = 1e-9


def square_pose() -> dict[str, Any]:
    """Waypoint 0 of examples/square.json, as the issue sent it."""
    return json.loads((ROOT / "examples" / "square.json").read_text())["waypoints"][0]


def ik(client: TestClient, seed: list[float] | None, method: str = "hiika") -> dict[str, Any]:
    body: dict[str, Any] = {"robot": "paper-arm", "poses": [square_pose()], "method": method}
    if seed is not None:
        body["seed"] = seed
    resp = client.post("/v1/ik", json=body)
    assert resp.status_code == 200, resp.text
    return resp.json()["results"][0]


def square_matrix() -> np.ndarray:
    """The tool pose of :func:`square_pose`, (4, 4) [m] (the quaternion made unit)."""
    wp = square_pose()
    quat = np.array([[wp["orientation"][k]] for k in "wxyz"])
    T = np.eye(4)
    T[:3, :3] = hiika.quaternions_to_matrices(*(quat / np.linalg.norm(quat)))[0]
    T[:3, 3] = [wp["position"][k] for k in "xyz"]
    return T


def some_turn_within(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether every joint of q (6,) [rad] has a 2*pi-equivalent within [lo, hi] (6,) [rad]."""
    cand = q[None] + 2 * np.pi * np.arange(-6, 7)[:, None]
    return bool(((cand >= lo - LIMIT_TOL) & (cand <= hi + LIMIT_TOL)).any(axis=0).all())


@pytest.mark.parametrize(("seed", "joint"), [
    ([1.5, 1.5, 1.5, 1e308, -1.5, -1.5], 3),  # the first request
    ([1e10, 0.0, 0.0, 0.0, 0.0, 0.0], 0),  # its second
    ([0.0, 0.0, 0.0, 0.0, -1e6, 0.0], 4),
    ([0.0, 0.0, 0.0, 0.0, 0.0, SEED_BOUND * (1 + 1e-12)], 5),
])  # fmt: skip
def test_a_seed_beyond_the_bound_is_a_422_naming_the_joint(
    client: TestClient, seed: list[float], joint: int
) -> None:
    resp = client.post("/v1/ik", json={"poses": [square_pose()], "seed": seed})
    body = assert_problem(resp, 422, ["body", "seed", joint])
    assert len(body["errors"]) == 1


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_a_non_finite_seed_is_a_422_naming_the_joint(client: TestClient, literal: str) -> None:
    head = json.dumps({"poses": [square_pose()]})[:-1]
    raw = head + ', "seed": [0, 0, ' + literal + ", 0, 0, 0]}"
    resp = client.post("/v1/ik", content=raw, headers={"content-type": JSON})
    assert_problem(resp, 422, ["body", "seed", 2], "finite_number")


def test_the_schema_bound_is_the_solvers() -> None:
    # The schema refuses what the solver would, so that no seed reaches hiika to be refused
    # there (its error would not name the seed field).
    arm = hiika.load_robot("paper-arm")
    T = hiika.forward_kinematics(arm, 0.5 * (arm.q_min + arm.q_max))
    assert hiika.solve_ik(arm, T, seed=[SEED_BOUND, -SEED_BOUND, 0, 0, 0, 0]).exists.any()
    with pytest.raises(hiika.InvalidJoints, match="seed joint 2"):
        hiika.solve_ik(arm, T, seed=[0, -SEED_BOUND * (1 + 1e-12), 0, 0, 0, 0])


@pytest.fixture()
def robot_limits(client: TestClient) -> tuple[np.ndarray, np.ndarray]:
    """The paper arm's joint limits as the service publishes them, (6,) each [rad]."""
    lim = np.array(client.get("/v1/robots/paper-arm").json()["limits"]["position"])
    return lim[:, 0], lim[:, 1]


@pytest.mark.parametrize("method", ["hiika", "analytic"])
@pytest.mark.parametrize("seed", [
    [1.5, 1.5, 1.5, SEED_BOUND, -1.5, -1.5],  # the request at the bound
    [1.5, 1.5, 1.5, -SEED_BOUND, -1.5, -1.5],
    [SEED_BOUND, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.5, 1.5, 1.5, 1.5, -1.5, -1.5],
    [-SEED_BOUND] * 6,
])  # fmt: skip
def test_within_limits_is_the_same_with_and_without_a_seed(
    client: TestClient, robot_limits: tuple[np.ndarray, np.ndarray], method: str,
    seed: list[float],
) -> None:
    lo, hi = robot_limits
    base = ik(client, None, method)
    res = ik(client, seed, method)
    assert res["reason"] == "" and res["n_solutions"] == base["n_solutions"] == 8
    flags = {s["slot"]: s["within_limits"] for s in res["solutions"]}
    assert flags == {s["slot"]: s["within_limits"] for s in base["solutions"]}
    assert res["n_within_limits"] == base["n_within_limits"] >= 1
    arm = hiika.load_robot("paper-arm")
    T = square_matrix()
    for s, b in zip(res["solutions"], base["solutions"], strict=True):
        q = np.array(s["positions"])
        # The unseeded solution modulo 2*pi, reproducing the pose to the README's promise.
        d = np.angle(np.exp(1j * (q - np.array(b["positions"]))))
        assert s["slot"] == b["slot"] and np.abs(d).max() <= 1e-9
        dp, dr = hiika.pose_errors(hiika.forward_kinematics(arm, q), T)
        assert dp <= 1e-10 and dr <= 1e-9
        # Within the limits exactly where some 2*pi-equivalent is.
        assert s["within_limits"] == some_turn_within(q, lo, hi)
        if s["within_limits"]:
            assert np.all((q >= lo - LIMIT_TOL) & (q <= hi + LIMIT_TOL))
