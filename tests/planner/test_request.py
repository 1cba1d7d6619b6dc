"""The request schema: every error is located (a tuple, and the waypoint); the output is finite
JSON."""

from __future__ import annotations

import copy
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from hiika import load_robot, quaternions_to_matrices
from planner import (
    BlendReport,
    NonFiniteOutput,
    PlanOptions,
    SegmentSpeed,
    ToolLimits,
    plan,
    trajectory_document,
    trajectory_to_dict,
)
from planner.process_request import TOOL_SPEED_RANGE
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
    np.testing.assert_array_equal(req.start.positions, [1.5, 1.6, 1.5, 0.1, -1.5, -1.5])
    np.testing.assert_array_equal(req.start.velocities, np.zeros(6))  # the default: at rest
    np.testing.assert_array_equal(req.start.accelerations, np.zeros(6))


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


# ---------------------------------------------------------------------------------- process fields
def four_point_request() -> dict:
    """Four waypoints, so that defaults and overrides can land on different ones."""
    r = base_request()
    q = r["waypoints"][0]["orientation"]
    r["waypoints"] = [{"position": {"x": 0.3, "y": 0.1 * k, "z": 0.2}, "orientation": dict(q)}
                      for k in range(4)]  # fmt: skip
    return r


def test_a_request_without_process_fields_is_todays_plan():
    """No process field: every waypoint exact, its orientation fixed, no speed, no tool limit."""
    req = parse_request(four_point_request())
    p = req.process
    np.testing.assert_array_equal(p.blend_radius, np.zeros(4))
    np.testing.assert_array_equal(p.speed, np.full(4, np.inf))
    np.testing.assert_array_equal(p.roll_tolerance, np.zeros(4))
    assert p.tool_limits == ToolLimits()
    assert not (p.blended or p.free_roll or p.limits_tool)


def test_a_waypoints_values_override_the_defaults_on_that_waypoint_only():
    r = four_point_request()
    r["blend_radius"] = 0.005
    r["orientation_tolerance"] = {"about_tool_z": math.pi}
    r["waypoints"][2].update(blend_radius=0.0, orientation_tolerance={"about_tool_z": 0.1})
    r["waypoints"][1]["speed"] = 0.05
    r["waypoints"][3]["blend_radius"] = 0.02
    p = parse_request(r).process
    np.testing.assert_array_equal(p.blend_radius, [0.005, 0.005, 0.0, 0.02])
    np.testing.assert_array_equal(p.roll_tolerance, [math.pi, math.pi, 0.1, math.pi])
    np.testing.assert_array_equal(p.speed, [np.inf, 0.05, np.inf, np.inf])
    checked = p.check(4)  # the planner's own check accepts what the schema built
    np.testing.assert_array_equal(checked.roll_tolerance, p.roll_tolerance)


def test_tool_limits_are_taken_as_given_and_the_rest_stay_unset():
    r = four_point_request()
    r["tool_limits"] = {"linear_speed": 0.05, "angular_acceleration": 2.0}
    assert parse_request(r).process.tool_limits == ToolLimits(
        linear_speed=0.05, angular_acceleration=2.0)
    r["tool_limits"] = {"linear_speed": 0.05, "angular_speed": 1.0, "linear_acceleration": 3.0,
                        "angular_acceleration": 2.0}  # fmt: skip
    assert parse_request(r).process.tool_limits.as_dict() == r["tool_limits"]


def test_a_moving_start_keeps_its_velocities_and_accelerations():
    r = base_request()
    v, a = [0.1, -0.2, 0.0, 0.3, 0.0, -0.1], [1.0, 0.0, -0.5, 0.0, 0.0, 2.0]
    r["start"] = {"positions": [1.5, 1.6, 1.5, 0.1, -1.5, -1.5], "velocities": v}
    s = parse_request(r).start
    np.testing.assert_array_equal(s.velocities, v)
    np.testing.assert_array_equal(s.accelerations, np.zeros(6))
    assert s.moving
    r["start"]["accelerations"] = a
    s = parse_request(r).start
    np.testing.assert_array_equal(s.accelerations, a)
    assert s.positions.dtype == s.velocities.dtype == s.accelerations.dtype == np.float64


@pytest.mark.parametrize(
    "path, value",
    [
        ("waypoints.3.orientation_tolerance", {"about_tool_z": math.pi}),  # free: the bound
        ("waypoints.3.orientation_tolerance", {"about_tool_z": 0.0}),
        ("waypoints.1.blend_radius", 1.0),
        ("waypoints.1.blend_radius", 0.0),
        ("waypoints.0.speed", TOOL_SPEED_RANGE[1]),
        ("waypoints.0.speed", TOOL_SPEED_RANGE[0]),
        ("waypoints.3.speed", 0.1),  # the last waypoint's: unused, but not wrong
        ("blend_radius", 1.0),
        ("tool_limits", {}),
        ("tool_limits.angular_acceleration", 1e4),
    ],
)  # fmt: skip
def test_process_values_at_their_bounds_are_accepted(path, value):
    parse_request(edit_four(path, value))


def edit_four(path: str, value) -> dict:
    r = four_point_request()
    r["start"] = {"positions": [1.5, 1.6, 1.5, 0.1, -1.5, -1.5]}
    node: dict | list = r
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node.setdefault(k, {})  # type: ignore[index,union-attr]
    last = keys[-1]
    node[int(last) if last.isdigit() else last] = value  # type: ignore[index]
    return r


@pytest.mark.parametrize(
    "path, value, loc",
    [
        ("waypoints.3.orientation_tolerance", {"about_tool_z": 3.2},
         ("waypoints", 3, "orientation_tolerance", "about_tool_z")),
        ("waypoints.3.orientation_tolerance", {"about_tool_z": -0.1},
         ("waypoints", 3, "orientation_tolerance", "about_tool_z")),
        ("waypoints.3.orientation_tolerance", {"about_tool_z": "0.1"},
         ("waypoints", 3, "orientation_tolerance", "about_tool_z")),
        ("waypoints.3.orientation_tolerance", {"about_tool_z": True},
         ("waypoints", 3, "orientation_tolerance", "about_tool_z")),
        ("waypoints.3.orientation_tolerance", {"about_tool_z": float("nan")},
         ("waypoints", 3, "orientation_tolerance", "about_tool_z")),
        ("waypoints.3.orientation_tolerance", {},
         ("waypoints", 3, "orientation_tolerance", "about_tool_z")),
        ("waypoints.2.orientation_tolerance", {"about_tool_z": 0.1, "about_tool_x": 0.1},
         ("waypoints", 2, "orientation_tolerance", "about_tool_x")),
        ("waypoints.2.orientation_tolerance", 0.1, ("waypoints", 2, "orientation_tolerance")),
        ("waypoints.1.blend_radius", -1e-3, ("waypoints", 1, "blend_radius")),
        ("waypoints.1.blend_radius", 1.5, ("waypoints", 1, "blend_radius")),
        ("waypoints.1.blend_radius", "0.005", ("waypoints", 1, "blend_radius")),
        ("waypoints.1.blend_radius", float("inf"), ("waypoints", 1, "blend_radius")),
        ("waypoints.0.speed", 0.0, ("waypoints", 0, "speed")),
        ("waypoints.0.speed", -0.05, ("waypoints", 0, "speed")),
        ("waypoints.0.speed", TOOL_SPEED_RANGE[0] / 2, ("waypoints", 0, "speed")),
        ("waypoints.0.speed", 11.0, ("waypoints", 0, "speed")),
        ("waypoints.0.speed", False, ("waypoints", 0, "speed")),
        ("waypoints.0.speed", [0.05], ("waypoints", 0, "speed")),
        ("waypoints.2.bead", 1.0, ("waypoints", 2, "bead")),
        ("blend_radius", 2.0, ("blend_radius",)),
        ("blend_radius", -0.001, ("blend_radius",)),
        ("orientation_tolerance", {"about_tool_z": 4.0}, ("orientation_tolerance", "about_tool_z")),
        ("speed", 0.05, ("speed",)),  # no top-level speed: tool_limits.linear_speed is that
        ("tool_limits.linear_speed", 0.0, ("tool_limits", "linear_speed")),
        ("tool_limits.linear_speed", 20.0, ("tool_limits", "linear_speed")),
        ("tool_limits.angular_speed", 1000.0, ("tool_limits", "angular_speed")),
        ("tool_limits.linear_acceleration", -1.0, ("tool_limits", "linear_acceleration")),
        ("tool_limits.angular_acceleration", 1e5, ("tool_limits", "angular_acceleration")),
        ("tool_limits.angular_acceleration", "2", ("tool_limits", "angular_acceleration")),
        ("tool_limits.jerk", 1.0, ("tool_limits", "jerk")),
        ("start.velocities", [0.0] * 5, ("start", "velocities")),
        ("start.velocities", [0.0, "1", 0, 0, 0, 0], ("start", "velocities", 1)),
        ("start.accelerations", [0, 0, float("nan"), 0, 0, 0], ("start", "accelerations", 2)),
        ("start.jerks", [0.0] * 6, ("start", "jerks")),
    ],
)  # fmt: skip
def test_process_errors_are_located(path, value, loc):
    with pytest.raises(InvalidRequest) as err:
        parse_request(edit_four(path, value))
    assert [e[0] for e in err.value.errors] == [loc]
    assert err.value.loc == loc
    assert err.value.index == (loc[1] if loc[0] == "waypoints" else None)


def test_every_process_error_is_reported():
    r = edit_four("waypoints.1.blend_radius", -1.0)
    r["waypoints"][3]["orientation_tolerance"] = {"about_tool_z": 9.0}
    r["tool_limits"] = {"linear_speed": 0.0}
    with pytest.raises(InvalidRequest) as err:
        parse_request(r)
    assert {e[0] for e in err.value.errors} == {
        ("waypoints", 1, "blend_radius"), ("tool_limits", "linear_speed"),
        ("waypoints", 3, "orientation_tolerance", "about_tool_z")}  # fmt: skip


def test_the_process_fields_round_trip_through_the_schema():
    """The service hands the worker ``model_dump(mode="json")``: validated again, the same."""
    r = edit_four("waypoints.2.orientation_tolerance", {"about_tool_z": 0.3})
    r.update(blend_radius=0.004, tool_limits={"linear_speed": 0.1})
    r["waypoints"][1]["speed"] = 0.02
    req = PlanRequest.model_validate(r)
    assert PlanRequest.model_validate(req.model_dump(mode="json")) == req
    assert PlanRequest.model_validate(req.model_dump(mode="json", exclude_none=True)) == req


# ---------------------------------------------------------------------------------- output fields
def process_trajectory(**values) -> Trajectory:
    """small_trajectory with every process output set (values replace the defaults)."""
    t = small_trajectory()
    diag = Diagnostics(
        **{k: getattr(t.diagnostics, k) for k in ("stage_times", "utilisation",
           "max_deviation_position", "max_deviation_rotation", "duration",
           "time_optimal_duration", "duration_ratio", "path_samples", "warnings")},
        segment_speeds=(SegmentSpeed(0, 0.05, 0.031, "velocity", 4),),
        blends=(BlendReport(1, 0.005, 0.004, 0.0021),),
        tool_limits=values.pop("tool_limits", ToolLimits(linear_speed=0.05)),
    )  # fmt: skip
    fields = {"tool_speeds": np.array([0.0, 0.02, 0.0]), "waypoint_rolls": np.array([0.1, -0.2]),
              "blend_deviations": np.array([0.0, 0.0021]), **values}  # fmt: skip
    return replace(t, diagnostics=diag, **fields)


@pytest.mark.parametrize("layout", ["columns", "points"])
def test_the_document_writes_the_process_outputs(layout):
    back = json.loads(json.dumps(trajectory_to_dict(process_trajectory(), layout),
                                 allow_nan=False))  # fmt: skip
    assert back["tool_speed"] == [0.0, 0.02, 0.0]
    assert back["waypoint_rotations"] == [0.1, -0.2]
    assert back["blend_deviations"] == [0.0, 0.0021]
    d = back["diagnostics"]
    assert d["segment_speeds"] == [{"segment": 0, "requested": 0.05, "reached": 0.031,
                                    "limited_by": "velocity", "joint": 4}]  # fmt: skip
    assert d["blends"] == [{"waypoint": 1, "requested": 0.005, "radius": 0.004,
                            "deviation": 0.0021}]  # fmt: skip
    assert d["tool_limits"] == {"linear_speed": 0.05, "angular_speed": None,
                                "linear_acceleration": None, "angular_acceleration": None}
    doc = trajectory_document(process_trajectory(), layout)
    assert isinstance(doc["tool_speed"], np.ndarray) and doc["tool_speed"].dtype == np.float64


def test_a_trajectory_without_process_outputs_writes_empty_ones():
    d = trajectory_to_dict(small_trajectory())
    assert d["tool_speed"] == d["waypoint_rotations"] == d["blend_deviations"] == []
    assert d["diagnostics"]["segment_speeds"] == d["diagnostics"]["blends"] == []
    assert d["diagnostics"]["tool_limits"] == dict.fromkeys(ToolLimits().as_dict())
    seg = SegmentSpeed(2, None, 0.3)  # nothing requested: nulls, not NaN
    t = process_trajectory()
    t = replace(t, diagnostics=replace(t.diagnostics, segment_speeds=(seg,)))
    assert trajectory_to_dict(t)["diagnostics"]["segment_speeds"] == [
        {"segment": 2, "requested": None, "reached": 0.3, "limited_by": None, "joint": None}]


@pytest.mark.parametrize(
    "values, field",
    [
        ({"tool_speeds": np.array([0.0, np.nan, 0.0])}, "tool_speed"),
        ({"waypoint_rolls": np.array([0.0, np.inf])}, "waypoint_rotations"),
        ({"blend_deviations": np.array([np.nan, 0.0])}, "blend_deviations"),
        ({"tool_limits": ToolLimits(angular_speed=math.inf)},
         "diagnostics.tool_limits.angular_speed"),
    ],
)  # fmt: skip
def test_non_finite_process_outputs_are_refused(values, field):
    with pytest.raises(NonFiniteOutput) as err:
        trajectory_to_dict(process_trajectory(**values))
    assert err.value.field == field


def test_non_finite_reports_are_refused_where_they_lie():
    t = process_trajectory()
    for diag, field in (
        (replace(t.diagnostics, segment_speeds=(SegmentSpeed(0, 0.05, math.nan),)),
         "diagnostics.segment_speeds[0].reached"),
        (replace(t.diagnostics, segment_speeds=(SegmentSpeed(0, 0.1, 0.1),
                                                SegmentSpeed(1, math.inf, 0.1))),
         "diagnostics.segment_speeds[1].requested"),
        (replace(t.diagnostics, blends=(BlendReport(1, 0.005, 0.004, math.nan),)),
         "diagnostics.blends[0].deviation"),
    ):  # fmt: skip
        with pytest.raises(NonFiniteOutput) as err:
            trajectory_to_dict(replace(t, diagnostics=diag))
        assert err.value.field == field
