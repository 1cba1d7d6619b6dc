"""``joint_names`` of a plan request, through HTTP: the names of the trajectory in every layout.

They replace a preset's names and an inline model's own; a repeated name is a 422 problem at
its index; without them the names are the robot's, as before.
"""

from __future__ import annotations

import copy
from typing import Any

import pytest
from api_helpers import assert_problem
from fastapi.testclient import TestClient

from api.examples import TWO_POINTS
from tests.arms import PAPER_PRESET, inline_paper_arm

PRESET = PAPER_PRESET
NAMES = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
LAYOUTS = ("columns", "points", "ros")




def _names(client: TestClient, doc: dict[str, Any]) -> list[list[str]]:
    """Every list of joint names in the response to ``doc`` (the ros layout has two)."""
    resp = client.post("/v1/plan", json=doc)
    assert resp.status_code == 200, resp.text
    body = resp.json()
    found = [body["joint_names"]]
    if doc["layout"] == "ros":
        found.append(body["trajectory"]["joint_names"])
    return found


@pytest.mark.parametrize("layout", LAYOUTS)
def test_default_names_are_the_robots(client: TestClient, layout: str) -> None:
    found = _names(client, {**TWO_POINTS, "layout": layout})
    assert found == [PRESET["joint_names"]] * len(found)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_requests_names_name_every_layout(client: TestClient, layout: str) -> None:
    found = _names(client, {**TWO_POINTS, "layout": layout, "joint_names": NAMES})
    assert found == [NAMES] * (2 if layout == "ros" else 1)


def test_a_requests_names_win_over_an_inline_models(client: TestClient) -> None:
    own = [f"axis_{i}" for i in range(1, 7)]
    doc = {**copy.deepcopy(TWO_POINTS), "layout": "ros", "robot": inline_paper_arm(
        joint_names=own)}  # fmt: skip
    assert _names(client, doc) == [own, own]
    assert _names(client, {**doc, "joint_names": NAMES}) == [NAMES, NAMES]


@pytest.mark.parametrize(("names", "loc", "kind"), [
    (["a", "b", "c", "d", "a", "f"], ["body", "joint_names", 4], "duplicate_joint_name"),
    (["a", "b", "c", "d", "e", ""], ["body", "joint_names", 5], "string_too_short"),
    (["a", "b", "c", "d", "e", "f" * 65], ["body", "joint_names", 5], "string_too_long"),
    (["a", "b", "c", "d", "e"], ["body", "joint_names"], "too_short"),
])  # fmt: skip
def test_bad_names_are_located(client: TestClient, names: list[str], loc: list[Any],
                               kind: str) -> None:  # fmt: skip
    resp = client.post("/v1/plan", json={**TWO_POINTS, "joint_names": names})
    body = assert_problem(resp, 422, loc, kind)
    assert [e["loc"] for e in body["errors"]] == [loc]
    assert "{" not in body["errors"][0]["msg"]


def test_an_inline_models_repeated_name_is_located(client: TestClient) -> None:
    doc = {**TWO_POINTS, "robot": inline_paper_arm(joint_names=list("abcdea"))}
    assert_problem(client.post("/v1/plan", json=doc), 422, ["body", "robot", "joint_names", 5],
                   "duplicate_joint_name")  # fmt: skip


def test_the_document_says_the_names_and_the_presets(client: TestClient) -> None:
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    prop = schemas["PlanRequest"]["properties"]["joint_names"]
    array = next(s for s in prop["anyOf"] if s.get("type") == "array")
    assert array["uniqueItems"] is True and (array["minItems"], array["maxItems"]) == (6, 6)
    presets = [r["name"] for r in client.get("/v1/robots").json()["robots"]]
    for model in ("PlanRequest", "FKRequest", "IKRequest"):
        robot = schemas[model]["properties"]["robot"]["anyOf"]
        assert {"type": "string", "enum": presets} in robot, model
        assert not any("const" in s for s in robot), model
