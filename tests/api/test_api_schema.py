"""schemathesis against the app's own OpenAPI schema, in-process and deterministic.

Every documented operation gets examples generated from the schema (valid and invalid ones,
plus the documented examples, which include real plans); each response must not be a server
error and must match the documented status codes, media types, headers and schemas.
"""

from __future__ import annotations

import time

import hypothesis
import pytest
import schemathesis
from api_helpers import make_settings
from schemathesis.python import asgi
from schemathesis.specs.openapi import checks as openapi_checks

from api import create_app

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
