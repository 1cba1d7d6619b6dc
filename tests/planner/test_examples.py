"""Every example request plans, and its trajectory keeps every promise (independent checker).

The evidence is ``tests/trajectory_checks.py``: velocities, accelerations and jerks from
differences of positions, the request's path rebuilt from the JSON (scipy quaternions), the
promised tolerances written as literals there. The plan's own diagnostics are only checked to
agree with those independent values.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import hiika
from planner import parse_request, plan, trajectory_to_dict
from planner.__main__ import main as cli
from tests.trajectory_checks import (
    PRECISION,
    PRECISION_ROTATION,
    PROMISES,
    assert_diagnostics_consistent,
    check_document,
    check_trajectory,
    limits_of_request,
    waypoints_of_request,
)

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.json"))
NAMES = [p.name for p in EXAMPLES]


def test_the_examples_are_there():
    assert {"square.json", "circle.json", "helix.json", "near_singular.json"} <= set(NAMES)


@pytest.fixture(scope="module", params=EXAMPLES, ids=NAMES)
def planned(request):
    """(name, the request document, the plan, the independent findings)."""
    doc = json.loads(request.param.read_text())
    req = parse_request(doc)
    traj = plan(req.robot, req.waypoints, start=req.start, options=req.options, limits=req.limits,
                process=req.process)
    # The checker's inputs come from the document, not from the parsed request.
    robot = hiika.load_robot(doc["robot"])
    interp = doc.get("interpolation", {})
    start = doc.get("start", {}).get("positions")
    findings = check_trajectory(
        robot,
        waypoints_of_request(doc),
        traj,
        limits_of_request(robot, doc),
        sample_period=doc.get("sample_period", 0.004),
        start=None if start is None else np.array(start),
        precision=interp.get("precision", PRECISION),
        precision_rotation=interp.get("precision_rotation", PRECISION_ROTATION),
    )
    return request.param.name, doc, traj, findings


@pytest.mark.parametrize("promise", PROMISES)
def test_example_keeps_the_promise(planned, promise):
    _, _, _, findings = planned
    findings.raise_failures(promise)


def test_diagnostics_agree_with_the_independent_values(planned):
    _, doc, traj, findings = planned
    robot = hiika.load_robot(doc["robot"])
    assert_diagnostics_consistent(traj, findings, limits_of_request(robot, doc))


def test_example_moves_and_uses_its_limits(planned):
    """A plan that stood still, or crawled, would keep the limits trivially: each example comes
    within 2 % of a velocity, acceleration or jerk limit on some joint (independent peaks)."""
    _, doc, traj, findings = planned
    assert traj.times[-1] > 0.1
    peaks = [float(findings.dense_peak[name].max()) for name in findings.dense_peak]
    assert max(peaks) > 0.98, peaks
    assert np.all(np.diff(traj.waypoint_times) >= 0)
    if "start" in doc:
        assert traj.waypoint_times[0] > 0  # an approach move first


def test_output_is_finite_json(planned):
    _, _, traj, _ = planned
    d = json.loads(json.dumps(trajectory_to_dict(traj), allow_nan=False))
    assert len(d["time_from_start"]) == traj.times.size
    assert set(d["diagnostics"]["stage_times"]) >= {
        "sampling",
        "ik",
        "selection",
        "toppra",
        "jerk",
        "output",
    }


def test_near_singular_example_warns():
    path = next(p for p in EXAMPLES if p.name == "near_singular.json")
    req = parse_request(json.loads(path.read_text()))
    traj = plan(req.robot, req.waypoints, options=req.options)
    assert any("elbow" in w for w in traj.diagnostics.warnings)


def test_cli_writes_the_trajectory(tmp_path, capsys):
    out, png = tmp_path / "square.out.json", tmp_path / "square.png"
    src = next(p for p in EXAMPLES if p.name == "square.json")
    assert cli(["plan", str(src), "-o", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "duration" in text and "stage times" in text
    d = json.loads(out.read_text())
    assert len(d["waypoint_times"]) == 100
    assert png.stat().st_size > 10_000
    doc = json.loads(src.read_text())
    robot = hiika.load_robot(doc["robot"])
    findings = check_document(robot, waypoints_of_request(doc), d, limits_of_request(robot, doc),
                              sample_period=0.004)  # fmt: skip
    findings.raise_failures()


def test_cli_reports_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"robot": "paper-arm", "waypoints": []}))
    assert cli(["plan", str(bad)]) == 2
    assert "waypoints" in capsys.readouterr().err
