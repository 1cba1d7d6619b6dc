"""schemathesis against the app's own OpenAPI schema, in-process and deterministic.

Every documented operation gets examples generated from the schema (valid and invalid ones,
plus the documented examples, which include real plans); each response must not be a server
error and must match the documented status codes, media types, headers and schemas.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from typing import Any

import hypothesis
import pytest
import schemathesis
from api_helpers import LIMITS, make_settings
from openapi_spec_validator import validate
from schemathesis.python import asgi
from schemathesis.specs.openapi import checks as openapi_checks

from api import create_app
from api.examples import POSE_A, Q_A

#: Examples per operation; about 8 operations, so a few hundred cases in all.
MAX_EXAMPLES = 40

app = create_app(make_settings(max_deadline_s=10.0))
schema = schemathesis.openapi.from_asgi("/openapi.json", app)
schema.config.generation.update(max_examples=MAX_EXAMPLES)


@schemathesis.check
def no_internal_error(
    ctx: object, response: schemathesis.Response, case: schemathesis.Case
) -> None:
    """No 500 (a bug) and no 5xx other than the documented 503 (saturated) and 504 (deadline).

    Replaces schemathesis' not_a_server_error, which flags every 5xx: 503 and 504 are part of
    the contract here (bounded admission, enforced deadlines).
    """
    if response.status_code >= 500 and response.status_code not in (503, 504):
        raise AssertionError(f"server error {response.status_code}: {response.text[:500]}")


@pytest.fixture(scope="module", autouse=True)
def _warm_pool() -> None:
    """Start the app's lifespan (schemathesis keeps it for the process) and wait until ready."""
    with asgi.get_client(app) as c:
        end = time.monotonic() + 120
        while c.get("/readyz").status_code != 200:
            assert time.monotonic() < end, "the worker pool did not become ready"
            time.sleep(0.1)


CHECKS = [
    no_internal_error,
    openapi_checks.status_code_conformance,
    openapi_checks.content_type_conformance,
    openapi_checks.response_headers_conformance,
    openapi_checks.response_schema_conformance,
    openapi_checks.negative_data_rejection,
]


@schema.parametrize()
@hypothesis.settings(
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=list(hypothesis.HealthCheck),
    max_examples=MAX_EXAMPLES,
)
def test_every_response_matches_the_schema(case: schemathesis.Case) -> None:
    case.call_and_validate(checks=CHECKS)


# ------------------------------------------------------------------- the process fields (issue 11)
def _component(name: str) -> dict:
    return app.openapi()["components"]["schemas"][name]


def _unit(prop: dict) -> str:
    """The bracketed unit of a property's description: ``"... [m/s]."`` -> ``"m/s"``."""
    text = prop.get("description", "")
    return text[text.rindex("[") + 1:text.rindex("]")] if "[" in text else ""


@pytest.mark.parametrize(
    "model, field, unit",
    [
        ("Waypoint", "blend_radius", "m"),
        ("Waypoint", "speed", "m/s"),
        ("Waypoint", "orientation_tolerance", "rad"),
        ("OrientationTolerance", "about_tool_z", "rad"),
        ("PlanRequest", "blend_radius", "m"),
        ("PlanRequest", "orientation_tolerance", "rad"),
        ("PlanRequest", "tool_limits", "m/s, rad/s, m/s^2, rad/s^2"),
        ("ToolLimitsModel", "linear_speed", "m/s"),
        ("ToolLimitsModel", "angular_speed", "rad/s"),
        ("ToolLimitsModel", "linear_acceleration", "m/s^2"),
        ("ToolLimitsModel", "angular_acceleration", "rad/s^2"),
        ("StartState", "velocities", "rad/s"),
        ("StartState", "accelerations", "rad/s^2"),
        ("PlanColumns", "tool_speed", "m/s"),
        ("PlanPoints", "tool_speed", "m/s"),
        ("PlanColumns", "waypoint_rotations", "rad"),
        ("PlanPoints", "blend_deviations", "m"),
        ("SegmentSpeedOut", "requested", "m/s"),
        ("SegmentSpeedOut", "reached", "m/s"),
        ("BlendOut", "requested", "m"),
        ("BlendOut", "radius", "m"),
        ("BlendOut", "deviation", "m"),
        ("ToolLimitsOut", "angular_acceleration", "rad/s^2"),
    ],
)  # fmt: skip
def test_openapi_describes_the_process_fields_with_units(model: str, field: str, unit: str):
    assert unit in _unit(_component(model)["properties"][field])


def test_the_response_always_holds_the_process_outputs():
    for model in ("PlanColumns", "PlanPoints"):
        assert {"tool_speed", "waypoint_rotations", "blend_deviations"} <= set(
            _component(model)["required"])
    assert {"segment_speeds", "blends", "tool_limits"} <= set(
        _component("PlanDiagnostics")["required"])
    waypoint = _component("PlanRequest")["properties"]["waypoints"]["items"]["$ref"]
    assert waypoint.endswith("/Waypoint")


def _process_document(layout: str, **change: object) -> dict:
    """The output document of a three-sample trajectory with every process output set."""
    import dataclasses

    import numpy as np

    from api import worker
    from planner import (
        BlendReport,
        Diagnostics,
        Limits,
        SegmentSpeed,
        ToolLimits,
        Trajectory,
        trajectory_document,
    )

    n = 3
    diag = Diagnostics(
        stage_times={"ik": 0.001}, utilisation={k: np.full(6, 0.5) for k in
                                                ("velocity", "acceleration", "jerk")},
        max_deviation_position=1e-5, max_deviation_rotation=1e-4, duration=0.008,
        time_optimal_duration=0.006, duration_ratio=4 / 3, path_samples=2,
        segment_speeds=(SegmentSpeed(0, 0.05, 0.031, "velocity", 4),),
        blends=(BlendReport(1, 0.005, 0.004, 0.0021),), tool_limits=ToolLimits(linear_speed=0.05),
    )  # fmt: skip
    traj = Trajectory(
        times=np.array([0.0, 0.004, 0.008]), positions=np.zeros((n, 6)),
        velocities=np.zeros((n, 6)), accelerations=np.zeros((n, 6)),
        waypoint_times=np.array([0.0, 0.008]), branches=np.array([3, 3]),
        waypoint_positions=np.zeros((2, 6)), joint_names=tuple(f"j{i}" for i in range(6)),
        diagnostics=diag, jerks=np.zeros((n, 6)), evaluate=lambda t: (np.zeros((t.size, 6)),) * 4,
        approach_duration=0.0,
        limits=Limits(np.full(6, -3.0), np.full(6, 3.0), np.ones(6), np.ones(6), np.ones(6)),
        tool_speeds=np.array([0.0, 0.03, 0.0]), waypoint_rolls=np.array([0.1, -0.2]),
        blend_deviations=np.array([0.0, 0.0021]),
    )  # fmt: skip
    doc = trajectory_document(dataclasses.replace(traj, **change), layout)  # type: ignore[arg-type]
    doc["versions"] = worker.versions()
    return doc


@pytest.mark.parametrize("layout", ["columns", "points"])
def test_the_worker_writes_the_process_outputs_through_the_response_model(layout: str):
    import json

    import numpy as np
    from pydantic import TypeAdapter

    from api import worker
    from api.schemas import PlanResponse

    body, why = worker._dump_plan(_process_document(layout), layout)
    assert why == ""
    TypeAdapter(PlanResponse).validate_json(body)  # the whole document, samples included
    got = json.loads(body)
    assert got["tool_speed"] == [0.0, 0.03, 0.0]
    assert got["waypoint_rotations"] == [0.1, -0.2]
    assert got["diagnostics"]["segment_speeds"][0]["joint"] == 4
    assert got["diagnostics"]["tool_limits"]["angular_speed"] is None
    body, why = worker._dump_plan(
        _process_document(layout, tool_speeds=np.array([0.0, 0.03])), layout)
    assert not body and "tool_speed" in why  # two speeds for three samples
    body, why = worker._dump_plan(
        _process_document(layout, tool_speeds=np.array([0.0, -0.03, 0.0])), layout)
    assert not body and "tool_speed" in why


# ------------------------------------------------- every property described, with its unit (#13)
#: The unit symbols a description may use in brackets: SI base and derived units, ns for ROS
#: times, N for efforts, "1" for a dimensionless number, and the exponents of s^2 and s^3.
UNIT_SYMBOLS = {"m", "rad", "s", "ns", "N", "1", "2", "3"}
UNIT = re.compile(r"\[([^\[\]]*)\]")


def _is_unit(text: str) -> bool:
    """Whether a bracketed text is a unit list: ``m/s``, ``rad/s^2``, ``m, rad``, ``1``."""
    symbols = [t for t in re.split(r"[ ,/^*]+", text) if t]
    return bool(symbols) and all(t in UNIT_SYMBOLS for t in symbols)


def _says_unit(description: str) -> bool:
    return any(_is_unit(group) for group in UNIT.findall(description))


@pytest.mark.parametrize(
    "text, unit",
    [("Speed [m/s].", True), ("[rad/s^2]", True), ("[m, rad]", True), ("Ratio [1].", True),
     ("[N m]", True), ("rows [R p; 0 0 0 1]", False), ("[lo, hi]", False), ("[0, 1e9)", False),
     ("in metres", False), ("[]", False), ("[kg]", False)],
)  # fmt: skip
def test_the_unit_check_tells_units_from_other_brackets(text: str, unit: bool):
    assert _says_unit(text) is unit


def _is_number(prop: dict[str, Any]) -> bool:
    """A number, an array (of arrays...) of numbers, or either of them or null."""
    if "anyOf" in prop:
        return any(_is_number(p) for p in prop["anyOf"])
    if prop.get("type") == "array":
        return _is_number(prop.get("items", {}))
    return prop.get("type") == "number"


def _properties(node: Any, where: str) -> Iterator[tuple[str, dict[str, Any]]]:
    """Every property of every object under ``node``, inline ones included, as (path, schema);
    the columns of a closed map (``patternProperties`` ``^name$``) count as properties."""
    if isinstance(node, dict):
        for name, prop in node.get("properties", {}).items():
            yield f"{where}.{name}", prop
        for pattern, prop in node.get("patternProperties", {}).items():
            yield f"{where}.{pattern.strip('^$')}", prop
        for key, value in node.items():
            yield from _properties(value, f"{where}/{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _properties(value, f"{where}/{i}")


def _documents() -> list[dict[str, Any]]:
    """The document as served without and with a bearer token configured."""
    return [create_app(make_settings()).openapi(),
            create_app(make_settings(auth_token="t0ken")).openapi()]  # fmt: skip


@pytest.mark.parametrize("doc", _documents(), ids=["open", "token"])
def test_every_property_of_every_schema_is_described(doc: dict[str, Any]):
    props = list(_properties(doc["components"]["schemas"], "schemas"))
    assert len(props) > 200  # the walk reaches the schemas' properties
    missing = [path for path, prop in props if not prop.get("description", "").strip()]
    assert missing == []


@pytest.mark.parametrize("doc", _documents(), ids=["open", "token"])
def test_every_number_says_its_unit(doc: dict[str, Any]):
    numbers = [(path, prop) for path, prop in _properties(doc["components"]["schemas"],
                                                          "schemas") if _is_number(prop)]
    assert len(numbers) > 80
    assert [path for path, prop in numbers if not _says_unit(prop.get("description", ""))] == []


def _referenced(node: Any) -> set[str]:
    if isinstance(node, dict):
        out = {node["$ref"].split("/")[-1]} if isinstance(node.get("$ref"), str) else set()
        for value in node.values():
            out |= _referenced(value)
        return out
    if isinstance(node, list):
        return set().union(*(_referenced(v) for v in node)) if node else set()
    return set()


@pytest.mark.parametrize("doc", _documents(), ids=["open", "token"])
def test_no_component_is_unreferenced(doc: dict[str, Any]):
    schemas = doc["components"]["schemas"]
    # Reachable from the paths, through the components they refer to.
    reached, todo = set(), _referenced(doc["paths"])
    while todo:
        name = todo.pop()
        reached.add(name)
        todo |= _referenced(schemas[name]) - reached
    assert set(schemas) - reached == set()
    assert "HTTPValidationError" not in schemas and "ValidationError" not in schemas


@pytest.mark.parametrize("doc", _documents(), ids=["open", "token"])
def test_the_document_validates(doc: dict[str, Any]):
    validate(doc)  # openapi-spec-validator: raises on an invalid document


def test_stage_times_are_the_plans_stages(client: Any):
    """A real plan, from an off-path start (so the approach stage runs), reports every stage
    the document lists, and the document lists no other."""
    body = client.get("/v1/examples/square").json()
    home = client.get(f"/v1/robots/{body['robot']}").json()["home"]
    resp = client.post("/v1/plan", json={**body, "start": {"positions": home}})
    assert resp.status_code == 200, resp.text
    times = resp.json()["diagnostics"]["stage_times"]
    component = _component("StageTimes")
    assert set(times) == set(component["properties"])
    assert component["additionalProperties"] is False
    assert times["approach"] > 0.0 and times["ik"] > 0.0
    for name, prop in component["properties"].items():
        assert prop["type"] == "number" and "default" not in prop, name


def test_stage_times_refuse_an_unknown_stage_and_a_null():
    from pydantic import ValidationError

    from api.schemas import StageTimes

    assert StageTimes.model_validate({"ik": 0.5}).ik == 0.5  # a stage may be left out
    for bad in ({"ik": 0.5, "warmup": 0.1}, {"ik": None}, {"ik": -1.0}):
        with pytest.raises(ValidationError):
            StageTimes.model_validate(bad)


# ------------------------------------------------------------------ the server's list bounds
def test_the_document_bounds_lists_as_this_server_does(client: Any) -> None:
    """maxItems of waypoints, poses and joint vectors are this server's settings: one more is
    refused (too_long, located), as many is not refused for its length."""
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    cases = (("PlanRequest", "waypoints", "max_waypoints", "/v1/plan", POSE_A),
             ("IKRequest", "poses", "max_poses", "/v1/ik", POSE_A),
             ("FKRequest", "positions", "max_joint_vectors", "/v1/fk", Q_A))  # fmt: skip
    for component, prop, setting, path, item in cases:
        body: dict[str, Any] = {"deadline_s": 1e-9} if path == "/v1/plan" else {}
        limit = LIMITS[setting]
        assert schemas[component]["properties"][prop]["maxItems"] == limit, component
        over = client.post(path, json={**body, prop: [item] * (limit + 1)})
        assert over.status_code == 422, over.text
        assert over.json()["errors"][0]["loc"] == ["body", prop], over.text
        assert over.json()["errors"][0]["type"] == "too_long", over.text
        at = client.post(path, json={**body, prop: [item] * limit})
        assert not any(e["type"] == "too_long" for e in at.json().get("errors", [])), at.text
