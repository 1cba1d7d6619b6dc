"""Every example request plans, and its trajectory keeps every promise on dense samples."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiika.kinematics import forward_kinematics, pose_errors
from planner import parse_request, plan, trajectory_to_dict
from planner.__main__ import main as cli

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.json"))
NAMES = [p.name for p in EXAMPLES]


def test_the_examples_are_there():
    assert {"square.json", "circle.json", "helix.json", "near_singular.json"} <= set(NAMES)


@pytest.fixture(scope="module", params=EXAMPLES, ids=NAMES)
def planned(request):
    req = parse_request(json.loads(request.param.read_text()))
    traj = plan(req.robot, req.waypoints, start=req.start, options=req.options, limits=req.limits)
    return request.param.name, req, traj


def test_limits_hold_on_dense_samples(planned):
    _, req, traj = planned
    lim = traj.extras["limits"]
    t = np.arange(0.0, traj.diagnostics.duration, 1e-3)
    t = np.append(t, traj.diagnostics.duration)
    q, qd, qdd, qddd = traj.extras["evaluate"](t)
    assert np.max(np.abs(qd) / lim.v_max) <= 1 + 1e-6
    assert np.max(np.abs(qdd) / lim.a_max) <= 1 + 1e-6
    assert np.max(np.abs(qddd) / lim.j_max) <= 1 + 1e-6
    assert np.all(q >= req.robot.q_min - 1e-9) and np.all(q <= req.robot.q_max + 1e-9)
    for name in ("velocity", "acceleration", "jerk"):
        assert np.all(traj.diagnostics.utilisation[name] <= 1 + 1e-6)


def test_waypoints_are_reached_exactly(planned):
    _, req, traj = planned
    q, *_ = traj.extras["evaluate"](traj.waypoint_times)
    dp, dr = pose_errors(forward_kinematics(req.robot, q), req.waypoints)
    assert dp.max() <= 1e-6 and dr.max() <= 1e-6
    np.testing.assert_allclose(q, traj.waypoint_positions, atol=1e-9)


def test_starts_and_ends_at_rest_with_increasing_times(planned):
    _, req, traj = planned
    assert traj.times[0] == 0.0 and np.all(np.diff(traj.times) > 0)
    assert traj.times[-1] == pytest.approx(traj.diagnostics.duration, abs=1e-12)
    for arr in (traj.velocities, traj.accelerations):
        assert np.abs(arr[0]).max() <= 1e-9 and np.abs(arr[-1]).max() <= 1e-9
    assert np.all(np.diff(traj.waypoint_times) >= 0)
    if req.start is not None:
        np.testing.assert_array_equal(traj.positions[0], req.start)
        assert traj.waypoint_times[0] > 0


def test_output_is_finite_json(planned):
    _, _, traj = planned
    d = json.loads(json.dumps(trajectory_to_dict(traj), allow_nan=False))
    assert len(d["time_from_start"]) == traj.times.size
    assert set(d["diagnostics"]["stage_times"]) >= {
        "sampling",
        "ik",
        "selection",
        "toppra",
        "ruckig",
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


def test_cli_reports_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"robot": "paper-arm", "waypoints": []}))
    assert cli(["plan", str(bad)]) == 2
    assert "waypoints" in capsys.readouterr().err
