"""``"layout": "ros"``: the plan as a ROS 2 trajectory_msgs/msg/JointTrajectory, through HTTP.

The response is checked against the schema the service publishes (``/openapi.json``, JSON
Schema 2020-12 as OpenAPI 3.1 uses it) and against the same plan in the columns layout.
"""

from __future__ import annotations

import json

import numpy as np
from fastapi.testclient import TestClient
from jsonschema import Draft202012Validator

from api.examples import TWO_POINTS


def _validator(client: TestClient, name: str) -> Draft202012Validator:
    doc = client.get("/openapi.json").json()
    schema = {"$ref": f"#/components/schemas/{name}", "components": doc["components"]}
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


def test_plan_in_the_ros_layout_matches_its_response_schema(client: TestClient) -> None:
    resp = client.post("/v1/plan", json={**TWO_POINTS, "layout": "ros"})
    assert resp.status_code == 200, resp.text
    body = resp.json()
    errors = [f"{list(e.absolute_path)}: {e.message}"
              for e in _validator(client, "PlanRos").iter_errors(body)]  # fmt: skip
    assert not errors, errors[:5]
    # The plan response's published schema takes it too, and not as another layout.
    plan_schema = client.get("/openapi.json").json()["paths"]["/v1/plan"]["post"]["responses"]
    ref = plan_schema["200"]["content"]["application/json"]["schema"]
    assert "#/components/schemas/PlanRos" in json.dumps(ref)
    for other in ("PlanColumns", "PlanPoints"):
        assert not _validator(client, other).is_valid(body), other

    msg = body["trajectory"]
    assert body["layout"] == "ros" and set(msg) == {"header", "joint_names", "points"}
    assert msg["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert msg["joint_names"] == body["joint_names"] == [f"joint_{i}" for i in range(1, 7)]
    for p in msg["points"]:
        assert set(p) == {"positions", "velocities", "accelerations", "effort",
                          "time_from_start"} and p["effort"] == []  # fmt: skip
        assert set(p["time_from_start"]) == {"sec", "nanosec"}

    # The same trajectory as the columns layout (the planner is deterministic).
    cols = client.post("/v1/plan", json=TWO_POINTS).json()
    ns = [p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"]
          for p in msg["points"]]  # fmt: skip
    assert ns == [round(t * 1e9) for t in cols["time_from_start"]]
    for key in ("positions", "velocities", "accelerations"):
        np.testing.assert_array_equal([p[key] for p in msg["points"]], cols[key])
    assert body["waypoint_times"] == cols["waypoint_times"]


def test_the_summary_comes_first_in_the_response_text(client: TestClient) -> None:
    for layout, samples in (("columns", '"time_from_start":['), ("points", '"points":['),
                            ("ros", '"trajectory":{')):  # fmt: skip
        text = client.post("/v1/plan", json={**TWO_POINTS, "layout": layout}).text
        first = text.index(samples)
        for small in ('"diagnostics"', '"versions"', '"waypoint_times"', '"joint_names"'):
            assert text.index(small) < first, (layout, small)
        assert "-0.0," not in text and "-0.0]" not in text, layout
