"""Every message a client reads is filled in and names the value that is wrong.

pydantic fills only the plain ``{name}`` placeholders of a custom error's template: a format
spec (``{norm:.6g}``) or a conversion (``{name!r}``) once reached clients as it stood. Each
rule of the request models (an error type of our own, raised through
:func:`planner.poses.document_error`) is triggered here over HTTP, and a walk of the source
checks that no rule is left without a request that triggers it.
"""

from __future__ import annotations

import ast
import copy
import math
import string
from pathlib import Path
from typing import Any

import pytest
from api_helpers import assert_problem
from fastapi.testclient import TestClient

from api.examples import POSE_A, TWO_POINTS
from planner.poses import QUATERNION_NORM_TOLERANCE

ROOT = Path(__file__).resolve().parents[2]
TOL = f"{QUATERNION_NORM_TOLERANCE:g}"


def _scaled(orientation: dict[str, float], norm: float) -> dict[str, float]:
    n = math.sqrt(sum(v * v for v in orientation.values()))
    return {k: v * norm / n for k, v in orientation.items()}


def _plan_with_norm(i: int, norm: float) -> dict[str, Any]:
    doc = copy.deepcopy(TWO_POINTS)
    doc["waypoints"][i]["orientation"] = _scaled(doc["waypoints"][i]["orientation"], norm)
    return doc


INLINE = {"dh": {"a": [0.0] * 6, "alpha": [0.0, math.pi / 2, -math.pi / 2, -math.pi / 2,
                                            math.pi / 2, -math.pi / 2],
                 "d": [0.0, 0.0, 0.2551, 0.0, 0.2828, 0.0]},
          "flange": {"a": 0.1415, "alpha": math.pi / 2, "theta": math.pi},
          "limits": {"position": [[0.0, 3.0]] * 6, "velocity": [1.0] * 6,
                     "acceleration": [1.0] * 6, "jerk": [1.0] * 6}}  # fmt: skip
ZERO = {"position": POSE_A["position"], "orientation": {"w": 0.0, "x": 0.0, "y": 0.0, "z": 0.0}}

#: error type -> requests that break the rule: (path, body, loc, where, words the message
#: must hold: the value sent and the bound).
TRIGGERS: dict[str, list[tuple[str, dict[str, Any], list[Any], str, list[str]]]] = {
    "duplicate_joint_name": [
        ("/v1/plan", {**TWO_POINTS, "joint_names": ["a", "b", "c", "b", "e", "f"]},
         ["body", "joint_names", 3], "joint_names[3]", ["'b'", "index 1"]),
        ("/v1/plan", {**TWO_POINTS, "robot": {**INLINE, "joint_names": list("abcdea")}},
         ["body", "robot", "joint_names", 5], "robot.joint_names[5]", ["'a'", "index 0"]),
    ],
    "quaternion_norm": [
        ("/v1/plan", _plan_with_norm(1, 0.5), ["body", "waypoints", 1, "orientation"],
         "waypoints[1].orientation", ["norm is 0.5;", f"within {TOL} of 1"]),
        ("/v1/plan", _plan_with_norm(0, 1.25), ["body", "waypoints", 0, "orientation"],
         "waypoints[0].orientation", ["norm is 1.25;", f"within {TOL} of 1"]),
        ("/v1/ik", {"poses": [POSE_A, POSE_A, ZERO]}, ["body", "poses", 2, "orientation"],
         "poses[2].orientation", ["norm is 0;", f"within {TOL} of 1"]),
    ],
    "unknown_robot": [
        ("/v1/plan", {**TWO_POINTS, "robot": "ur5"}, ["body", "robot"], "robot",
         ["'ur5'", "paper-arm"]),
        ("/v1/fk", {"robot": "kuka-kr6", "positions": [[0.0] * 6]}, ["body", "robot"], "robot",
         ["'kuka-kr6'", "paper-arm"]),
    ],
}  # fmt: skip

CASES = [(kind, *case) for kind, cases in TRIGGERS.items() for case in cases]


@pytest.mark.parametrize(("kind", "path", "body", "loc", "where", "words"), CASES)
def test_a_broken_rule_gets_a_filled_located_message(
    client: TestClient, kind: str, path: str, body: dict[str, Any], loc: list[Any], where: str,
    words: list[str],
) -> None:  # fmt: skip
    problem = assert_problem(client.post(path, json=body), 422, loc, kind)
    texts = [problem["detail"]] + [e["msg"] for e in problem["errors"]]
    for text in texts:
        assert "{" not in text and "}" not in text, f"an unfilled placeholder: {text!r}"
    (msg,) = [e["msg"] for e in problem["errors"] if e["loc"] == loc and e["type"] == kind]
    for word in words:
        assert word in msg, f"{word!r} not in {msg!r}"
    # The sentence says what is wrong, where: not "does not match the schema" for a request
    # the schema allows.
    assert problem["detail"].startswith(f"{where}: "), problem["detail"]
    assert msg in problem["detail"]
    assert "schema" not in problem["detail"]


def test_a_schema_error_keeps_its_sentence_and_is_located(client: TestClient) -> None:
    doc = copy.deepcopy(TWO_POINTS)
    doc["waypoints"][1]["position"]["y"] = "0.2"
    doc["sample_period"] = 0.0
    problem = assert_problem(client.post("/v1/plan", json=doc), 422)
    detail = problem["detail"]
    assert detail.startswith("The request does not match the schema: "), detail
    assert "(and 1 more)" in detail
    first = problem["errors"][0]
    assert first["msg"] in detail


def test_a_name_with_braces_is_echoed_as_sent(client: TestClient) -> None:
    # pydantic fills a template's placeholders key by key: a name holding "{known}" was
    # replaced by the list of presets.
    problem = assert_problem(client.post("/v1/fk", json={"robot": "{known}", "positions":
                             [[0.0] * 6]}), 422, ["body", "robot"], "unknown_robot")  # fmt: skip
    (msg,) = [e["msg"] for e in problem["errors"]]
    assert msg.startswith("no robot preset '{known}'; known: "), msg


def test_deadline_bound_refuses_a_denormal(client: TestClient) -> None:
    problem = assert_problem(client.post("/v1/plan", json={**TWO_POINTS, "deadline_s": 5e-324}),
                             422, ["body", "deadline_s"], "greater_than")  # fmt: skip
    assert "{" not in problem["detail"]


# ------------------------------------------------------------------------- the source, walked
def _calls(name: str) -> list[tuple[Path, ast.Call, ast.FunctionDef | None]]:
    """Every call of ``name`` in planner/ and api/, with the function it lies in."""
    out = []
    for package in ("planner", "api"):
        for path in sorted((ROOT / package).rglob("*.py")):
            tree = ast.parse(path.read_text(), str(path))
            for fn in [None, *[n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]]:
                body = tree if fn is None else fn
                for node in ast.walk(body):
                    if not isinstance(node, ast.Call):
                        continue
                    f = node.func
                    called = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                    if called == name:
                        out.append((path, node, fn))
    # Keep each call once, with its innermost function.
    seen: dict[int, tuple[Path, ast.Call, ast.FunctionDef | None]] = {}
    for path, node, fn in out:
        seen[id(node)] = (path, node, fn)
    return list(seen.values())


def test_pydantic_custom_errors_are_raised_only_with_filled_text() -> None:
    calls = _calls("PydanticCustomError")
    assert calls, "the walk found no PydanticCustomError at all: it is broken"
    for path, node, fn in calls:
        where = f"{path.relative_to(ROOT)}:{node.lineno}"
        # A template given to pydantic directly would be filled by pydantic (plain {name}
        # only): the one call is in document_error, with text filled by str.format.
        assert fn is not None and fn.name == "document_error", (
            f"{where}: raise custom errors through planner.poses.document_error")
        assert isinstance(node.args[1], ast.Name), where


def test_every_rule_is_triggered_and_its_template_fills() -> None:
    kinds: dict[str, str] = {}
    for path, node, _ in _calls("document_error"):
        where = f"{path.relative_to(ROOT)}:{node.lineno}"
        kind, template = node.args[0], node.args[1]
        assert isinstance(kind, ast.Constant) and isinstance(kind.value, str), where
        template_text = _constant_text(template, where)
        fields = {f for _, f, _, _ in string.Formatter().parse(template_text) if f}
        given = {k.arg for k in node.keywords if k.arg is not None}
        assert {f.split(".")[0].split("[")[0] for f in fields} <= given, (
            f"{where}: the template names {fields}, the call gives {given}")
        kinds[kind.value] = where
    assert kinds, "the walk found no document_error call: it is broken"
    untested = set(kinds) - set(TRIGGERS)
    assert not untested, f"rules no request of TRIGGERS breaks: {[kinds[k] for k in untested]}"


def _constant_text(node: ast.expr, where: str) -> str:
    """The text of a literal template (implicitly concatenated literals are one Constant)."""
    assert isinstance(node, ast.Constant) and isinstance(node.value, str), (
        f"{where}: the template must be a literal str.format template, not an f-string")
    return node.value
