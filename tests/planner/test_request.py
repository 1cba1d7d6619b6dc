"""The request schema: every error is located (a tuple, and the waypoint); the output is finite
JSON."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from hiika import load_robot, quaternions_to_matrices
from planner import NonFiniteOutput, PlanOptions, plan, trajectory_to_dict
from planner.request import (
    SAMPLE_PERIOD_RANGE,
    PlanRequest,
    matrix_to_quaternion,
    parse_request,
    pose_to_dict,
)
from planner.step_costs import COSTS
from planner.types import Diagnostics, InvalidRequest, Limits, Trajectory


def quaternion_to_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix (3, 3) of one unit quaternion, by the planner's one implementation."""
    return quaternions_to_matrices(*(np.array([c], dtype=np.float64) for c in (w, x, y, z)))[0]


def base_request() -> dict:
    q = {"w": math.cos(0.3), "x": 0.0, "y": math.sin(0.3), "z": 0.0}
    return {
        "robot": "paper-arm",
        "waypoints": [
            {"position": {"x": 0.3, "y": 0.1, "z": 0.2}, "orientation": dict(q)},
            {"position": {"x": 0.3, "y": 0.2, "z": 0.2}, "orientation": dict(q)},
        ],
    }


def test_minimal_request_uses_defaults():
    req = parse_request(base_request())
    assert req.robot.name == "paper-arm"
    assert req.waypoints.shape == (2, 4, 4)
    assert req.start is None and req.limits is None
    assert req.options.sample_period == 0.004 and req.options.densify
    R = req.waypoints[0, :3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(req.waypoints[1, :3, 3], [0.3, 0.2, 0.2])


def test_full_request():
    r = base_request()
    r.update(
        start={"positions": [1.5, 1.6, 1.5, 0.1, -1.5, -1.5]},
        interpolation={"densify": False, "max_step_translation": 0.01, "max_step_rotation": 0.1,
                       "precision": 0.002, "precision_rotation": 0.02},
        branch={"jump_threshold": 0.3, "cost": "l2", "weights": [1, 1, 1, 0.5, 0.5, 0.5]},
        limits={"velocity": [1, 1, 1, 1, 1, 1], "jerk_scale": 0.5},
        sample_period=0.002,
        ik_method="analytic",
    )  # fmt: skip
    req = parse_request(r)
    o = req.options
    assert (o.densify, o.max_step_translation, o.precision_rotation) == (False, 0.01, 0.02)
    assert (o.jump_threshold, o.cost, o.weights[3]) == (0.3, "l2", 0.5)
    assert (o.jerk_scale, o.velocity_scale, o.sample_period, o.ik_method) == (
        0.5,
        1.0,
        0.002,
        "analytic",
    )
    np.testing.assert_array_equal(req.limits.v_max, np.ones(6))
    np.testing.assert_array_equal(req.limits.a_max, req.robot.a_max)
    np.testing.assert_array_equal(req.start, [1.5, 1.6, 1.5, 0.1, -1.5, -1.5])


def test_inline_robot_matches_the_preset():
    preset = load_robot("paper-arm")
    d = preset.to_dict()
    flange = {"a": 0.1415, "alpha": math.pi / 2, "d": 0.0, "theta": math.pi}
    r = base_request()
    r["robot"] = {
        "name": "mine",
        "dh": {k: d["dh"][k] for k in ("a", "alpha", "d", "theta_offset")},
        "flange": flange,
        "limits": d["limits"],
        "T_world_base": np.eye(4).tolist(),
    }
    robot = parse_request(r).robot
    assert robot.name == "mine"
    np.testing.assert_allclose(robot.T_6_flange, preset.T_6_flange, atol=1e-15)
    r["robot"]["dh"]["alpha"] = [0.0] * 6  # all axes parallel: outside the family
    with pytest.raises(InvalidRequest) as err:
        parse_request(r)
    assert err.value.loc == ("robot", "dh")  # hiika's field, as a location in the request


def test_inline_robot_takes_joint_names():
    d = load_robot("paper-arm").to_dict()
    r = base_request()
    r["robot"] = {"dh": {k: d["dh"][k] for k in ("a", "alpha", "d", "theta_offset")},
                  "flange": {"a": 0.1415, "alpha": math.pi / 2, "theta": math.pi},
                  "limits": d["limits"], "joint_names": list("abcdef"), "description": "mine"}
    assert parse_request(r).robot.joint_names == tuple("abcdef")
    r["robot"]["joint_names"] = list("abcde")
    with pytest.raises(InvalidRequest) as err:
        parse_request(r)
    assert err.value.loc == ("robot", "joint_names")


def edit(path: str, value) -> dict:
    r = base_request()
    r.setdefault("limits", {})
    r.setdefault("start", {"positions": [1.5, 1.6, 1.5, 0.1, -1.5, -1.5]})
    keys = path.split(".")
    node = r
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = keys[-1]
    if value is KeyError:
        del node[last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return r


@pytest.mark.parametrize(
    "path, value, loc, field",
    [
        ("waypoints.1.orientation.w", 2.0, ("waypoints", 1, "orientation"),
         "waypoints[1].orientation"),
        ("waypoints.1.orientation.w", 1e200, ("waypoints", 1, "orientation"),
         "waypoints[1].orientation"),
        ("waypoints.1.orientation.w", 0.9, ("waypoints", 1, "orientation"),
         "waypoints[1].orientation"),
        ("waypoints.1.position.x", float("nan"), ("waypoints", 1, "position", "x"),
         "waypoints[1].position.x"),
        ("waypoints.0.position.z", float("inf"), ("waypoints", 0, "position", "z"),
         "waypoints[0].position.z"),
        ("waypoints.1.position.y", False, ("waypoints", 1, "position", "y"),
         "waypoints[1].position.y"),
        ("waypoints.1.position.y", "0.2", ("waypoints", 1, "position", "y"),
         "waypoints[1].position.y"),
        ("waypoints.1.position.y", KeyError, ("waypoints", 1, "position", "y"),
         "waypoints[1].position.y"),
        ("waypoints.1.orientation.q", 1.0, ("waypoints", 1, "orientation", "q"),
         "waypoints[1].orientation.q"),
        ("waypoints.1.color", "red", ("waypoints", 1, "color"), "waypoints[1].color"),
        ("colour", "red", ("colour",), "colour"),
        ("robot", "no-such-arm", ("robot",), "robot"),
        ("start.positions", [0.0] * 5, ("start", "positions"), "start.positions"),
        ("start.positions.2", float("nan"), ("start", "positions", 2), "start.positions[2]"),
        ("limits.velocity", [1, 1, 0, 1, 1, 1], ("limits", "velocity", 2), "limits.velocity[2]"),
        ("limits.jerk", [1, 1, 1, 1, 1, -1], ("limits", "jerk", 5), "limits.jerk[5]"),
        ("limits.velocity_scale", 0.0, ("limits", "velocity_scale"), "limits.velocity_scale"),
        ("limits.acceleration_scale", 1.5, ("limits", "acceleration_scale"),
         "limits.acceleration_scale"),
        ("limits.speed", 1.0, ("limits", "speed"), "limits.speed"),
        ("sample_period", 0.0, ("sample_period",), "sample_period"),
        ("sample_period", 0.0005, ("sample_period",), "sample_period"),
        ("ik_method", "magic", ("ik_method",), "ik_method"),
        ("waypoints", {}, ("waypoints",), "waypoints"),
    ],
)  # fmt: skip
def test_errors_are_located(path, value, loc, field):
    with pytest.raises(InvalidRequest) as err:
        parse_request(edit(path, value))
    assert err.value.loc == loc
    assert [e[0] for e in err.value.errors] == [loc]
    assert err.value.field == field  # the text of the location, for messages
    assert err.value.index == (loc[1] if loc[0] == "waypoints" and len(loc) > 1 else None)


def test_every_error_is_reported():
    r = edit("sample_period", 0.0)
    r["waypoints"][1]["position"]["x"] = "1"
    with pytest.raises(InvalidRequest) as err:
        parse_request(r)
    locs = {e[0] for e in err.value.errors}
    assert locs == {("sample_period",), ("waypoints", 1, "position", "x")}


def test_plan_checks_its_options_with_the_schema_bounds():
    """plan() called with arrays refuses what the schema refuses, at the request's location."""
    req = parse_request(base_request())
    lo = SAMPLE_PERIOD_RANGE[0]
    for opts, loc in ((PlanOptions(sample_period=lo / 2), ("sample_period",)),
                      (PlanOptions(jerk_scale=1.5), ("limits", "jerk_scale")),
                      (PlanOptions(cost="energy"), ("branch", "cost")),  # type: ignore[arg-type]
                      (PlanOptions(weights=(1.0,) * 5), ("branch", "weights")),
                      (PlanOptions(max_step_rotation=-1.0), ("interpolation", "max_step_rotation")),
                      (PlanOptions(ik_method="magic"), ("ik_method",))):  # fmt: skip
        with pytest.raises(InvalidRequest) as err:
            plan(req.robot, req.waypoints, options=opts)
        assert err.value.loc == loc


def test_ik_methods_are_hiikas():
    import hiika
    from planner.request import IK_METHODS

    assert IK_METHODS == tuple(hiika.METHODS)


def test_costs_are_defined_once():
    schema = PlanRequest.model_json_schema()
    assert tuple(schema["$defs"]["BranchOptions"]["properties"]["cost"]["enum"]) == COSTS
    for name in COSTS:
        assert f'"{name}":' in schema["$defs"]["BranchOptions"]["properties"]["cost"]["description"]


def test_quaternion_norm_tolerance():
    r = base_request()
    q = r["waypoints"][0]["orientation"]
    for k in q:
        q[k] *= 1.0 + 0.9e-3  # within tolerance: normalised
    T = parse_request(r).waypoints[0]
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-15)
    for k in q:
        q[k] *= 1.0 + 0.2e-3  # now 1.1e-3 off: rejected
    with pytest.raises(InvalidRequest, match="quaternion norm"):
        parse_request(r)


def test_quaternion_round_trip(rng):
    for _ in range(20):
        v = rng.normal(size=4)
        v /= np.linalg.norm(v)
        R = quaternion_to_matrix(*v)
        back = matrix_to_quaternion(R)
        np.testing.assert_allclose(quaternion_to_matrix(**back), R, atol=1e-14)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = [0.1, 0.2, 0.3]
    r = base_request()
    r["waypoints"][1] = pose_to_dict(T)
    np.testing.assert_allclose(parse_request(r).waypoints[1], T, atol=1e-14)


def small_trajectory(value: float = 0.0) -> Trajectory:
    n = 3
    diag = Diagnostics(
        stage_times={"ik": 0.001}, utilisation={"velocity": np.full(6, 0.5)},
        max_deviation_position=1e-5, max_deviation_rotation=1e-4, duration=0.008,
        time_optimal_duration=0.006, duration_ratio=4 / 3, path_samples=2, warnings=("w",),
    )  # fmt: skip
    q = np.zeros((n, 6))
    q[1, 2] = value
    return Trajectory(
        times=np.array([0.0, 0.004, 0.008]), positions=q, velocities=np.zeros((n, 6)),
        accelerations=np.zeros((n, 6)), waypoint_times=np.array([0.0, 0.008]),
        branches=np.array([3, 3]), waypoint_positions=np.zeros((2, 6)),
        joint_names=tuple(f"j{i}" for i in range(6)), diagnostics=diag, jerks=np.zeros((n, 6)),
        evaluate=lambda t: (np.zeros((t.size, 6)),) * 4, approach_duration=0.0,
        limits=Limits(np.full(6, -3.0), np.full(6, 3.0), np.ones(6), np.ones(6), np.ones(6)),
    )  # fmt: skip


@pytest.mark.parametrize("layout", ["columns", "points"])
def test_trajectory_to_dict(layout):
    d = trajectory_to_dict(small_trajectory(0.25), layout=layout)
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["joint_names"][0] == "j0" and back["branches"] == [3, 3]
    if layout == "columns":
        assert back["positions"][1][2] == 0.25 and back["time_from_start"][-1] == 0.008
    else:
        assert back["points"][1]["positions"][2] == 0.25
        assert set(back["points"][0]) == {
            "positions",
            "velocities",
            "accelerations",
            "time_from_start",
        }
    assert back["diagnostics"]["duration_ratio"] == pytest.approx(4 / 3)


def test_non_finite_output_is_refused():
    with pytest.raises(NonFiniteOutput) as err:
        trajectory_to_dict(small_trajectory(float("nan")))
    assert err.value.field == "positions"


def test_request_is_not_mutated():
    r = base_request()
    before = copy.deepcopy(r)
    parse_request(r)
    assert r == before


def _numeric(prop: dict) -> bool:
    if prop.get("type") == "number":
        return True
    if prop.get("type") == "array":
        return _numeric(prop.get("items", {}))
    return any(_numeric(p) for p in prop.get("anyOf", []))


def test_every_field_of_the_schema_is_documented_with_its_unit():
    """The OpenAPI document of POST /v1/plan is this schema: each field says what it is, and a
    number says its unit in brackets ([m], [rad/s], [1] for none)."""
    schema = PlanRequest.model_json_schema()
    models = {**schema["$defs"], "PlanRequest": schema}
    for name, model in models.items():
        assert model.get("description"), name
        for key, prop in model["properties"].items():
            assert prop.get("description"), f"{name}.{key}"
            if _numeric(prop):
                assert "[" in prop["description"], f"{name}.{key}: {prop['description']}"
