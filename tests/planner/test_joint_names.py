"""A request names its joints: top-level ``joint_names`` name the trajectory in every layout.

The names a controller knows replace the robot's (a preset's, an inline model's) and change
nothing else; six distinct, non-empty names of at most 64 characters, a repeated one refused at
its own index. The command line takes them in the same document.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner import (
    LAYOUTS,
    InvalidRequest,
    PlanRequest,
    Trajectory,
    parse_request,
    plan,
    trajectory_to_dict,
)
from planner.__main__ import main
from tests.arms import PAPER_PRESET, inline_paper_arm

ROOT = Path(__file__).resolve().parents[2]
SQUARE = json.loads((ROOT / "examples" / "square.json").read_text())
PRESET = PAPER_PRESET
NAMES = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]


def _request(**extra: Any) -> dict[str, Any]:
    """Two waypoints of the example square, not densified: a plan of a few hundred samples."""
    return {"robot": "paper-arm", "waypoints": copy.deepcopy(SQUARE["waypoints"][:2]),
            "interpolation": {"densify": False}, **extra}  # fmt: skip




def _names_in(doc: dict[str, Any], layout: str) -> list[list[str]]:
    """Every list of joint names a document of ``layout`` carries."""
    found = [doc["joint_names"]]
    if layout == "ros":
        found.append(doc["trajectory"]["joint_names"])
    return found


def _plan(data: dict[str, Any]) -> Trajectory:
    args = parse_request(data)
    return plan(args.robot, args.waypoints, start=args.start, options=args.options,
                limits=args.limits, process=args.process)  # fmt: skip


@pytest.fixture(scope="module")
def default_plan() -> Trajectory:
    return _plan(_request())


@pytest.fixture(scope="module")
def named_plan() -> Trajectory:
    return _plan(_request(joint_names=NAMES))


def test_default_names_are_the_presets(default_plan: Trajectory):
    assert PRESET["joint_names"] == [f"joint_{i}" for i in range(1, 7)]
    for layout in LAYOUTS:
        doc = json.loads(json.dumps(trajectory_to_dict(default_plan, layout)))
        assert _names_in(doc, layout) == [PRESET["joint_names"]] * len(_names_in(doc, layout))


@pytest.mark.parametrize("layout", LAYOUTS)
def test_request_names_appear_in_every_layout(layout: str, named_plan: Trajectory,
                                              default_plan: Trajectory):  # fmt: skip
    doc = json.loads(json.dumps(trajectory_to_dict(named_plan, layout)))
    names = _names_in(doc, layout)
    assert names == [NAMES] * (2 if layout == "ros" else 1)
    # The names are all that changed: the same samples, bit for bit.
    ref = json.loads(json.dumps(trajectory_to_dict(default_plan, layout)))
    assert {k: v for k, v in doc.items() if k not in ("joint_names", "diagnostics", "trajectory")} \
        == {k: v for k, v in ref.items() if k not in ("joint_names", "diagnostics", "trajectory")}
    if layout == "ros":
        assert doc["trajectory"]["points"] == ref["trajectory"]["points"]


def test_request_names_win_over_an_inline_models():
    own = [f"own_{i}" for i in range(6)]
    args = parse_request(_request(robot=inline_paper_arm(joint_names=own)))
    assert args.robot.joint_names == tuple(own)
    args = parse_request(_request(robot=inline_paper_arm(joint_names=own), joint_names=NAMES))
    assert args.robot.joint_names == tuple(NAMES)
    # Only the names: the inline arm is still the paper arm's geometry and limits.
    preset = parse_request(_request()).robot
    for field in ("dh_a", "dh_alpha", "dh_d", "q_min", "q_max", "v_max", "a_max", "j_max"):
        np.testing.assert_allclose(getattr(args.robot, field), getattr(preset, field),
                                   rtol=0, atol=1e-15, err_msg=field)  # fmt: skip
    np.testing.assert_allclose(args.robot.T_6_flange, preset.T_6_flange, rtol=0, atol=1e-15)


def test_the_preset_keeps_its_names_after_a_named_request():
    parse_request(_request(joint_names=NAMES))
    assert parse_request(_request()).robot.joint_names == tuple(PRESET["joint_names"])


@pytest.mark.parametrize(("names", "locs"), [
    (["a", "b", "c", "a", "e", "f"], [("joint_names", 3)]),
    (["a", "b", "a", "d", "b", "a"], [("joint_names", 2), ("joint_names", 4), ("joint_names", 5)]),
    (["a", "b", "c", "d", "e", ""], [("joint_names", 5)]),
    (["a", "b", "c", "d", "e", "f" * 65], [("joint_names", 5)]),
    (["a", "b", "c", "d", "e"], [("joint_names",)]),
    (["a", "b", "c", "d", "e", "f", "g"], [("joint_names",)]),
    (["a", "b", "c", "d", "e", 6], [("joint_names", 5)]),
])  # fmt: skip
def test_bad_names_are_refused_where_they_are(names: list[Any], locs: list[tuple]):
    with pytest.raises(InvalidRequest) as err:
        parse_request(_request(joint_names=names))
    assert [loc for loc, _, _ in err.value.errors] == locs
    assert err.value.loc == locs[0]


def test_a_repeated_name_says_which_and_where():
    with pytest.raises(InvalidRequest) as err:
        parse_request(_request(joint_names=["a", "b", "c", "b", "e", "f"]))
    (loc, kind, msg), = err.value.errors
    assert (loc, kind) == (("joint_names", 3), "duplicate_joint_name")
    assert "'b'" in msg and "index 1" in msg and "{" not in msg


def test_an_inline_models_repeated_name_is_refused_where_it_is():
    with pytest.raises(InvalidRequest) as err:
        parse_request(_request(robot=inline_paper_arm(joint_names=list("abcdeb"))))
    assert [loc for loc, _, _ in err.value.errors] == [("robot", "joint_names", 5)]


def test_names_of_64_characters_are_taken():
    names = [str(i) * 64 for i in range(6)]
    assert parse_request(_request(joint_names=names)).robot.joint_names == tuple(names)


def test_the_schema_says_what_it_takes():
    schema = PlanRequest.model_json_schema()
    prop = schema["properties"]["joint_names"]
    array = next(s for s in prop["anyOf"] if s.get("type") == "array")
    assert (array["minItems"], array["maxItems"], array["uniqueItems"]) == (6, 6, True)
    assert (array["items"]["minLength"], array["items"]["maxLength"]) == (1, 64)
    assert "overrid" in prop["description"] and "trajectory.joint_names" in prop["description"]
    # "robot": an enum of the presets (even of one), not a const.
    robot = schema["properties"]["robot"]["anyOf"]
    names = next(s for s in robot if s.get("type") == "string")
    presets = sorted(p.stem for p in (ROOT / "hiika" / "robots").glob("*.toml"))
    assert names == {"type": "string", "enum": presets}


def test_the_command_line_takes_them(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    request, out = tmp_path / "named.json", tmp_path / "out.json"
    request.write_text(json.dumps(_request(joint_names=NAMES)))
    assert main(["plan", str(request), "-o", str(out), "--layout", "ros"]) == 0
    doc = json.loads(out.read_text())
    assert doc["joint_names"] == doc["trajectory"]["joint_names"] == NAMES

    request.write_text(json.dumps(_request(joint_names=[*NAMES[:5], NAMES[0]])))
    assert main(["plan", str(request)]) == 2
    assert "at joint_names[5] (duplicate_joint_name)" in capsys.readouterr().err
