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
from tests.process_checks import check_process_plan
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
#: The promises about the path that a process path (blends, a free roll) changes: those are
#: judged by ``tests/process_checks.py`` instead (see test_process_example_keeps_its_promises).
PATH_PROMISES = ("waypoints", "branches", "path")
PROCESS_KEYS = ("blend_radius", "orientation_tolerance", "tool_limits", "speed")


def is_process(doc: dict) -> bool:
    """Whether a request uses a process option (at the top or on a waypoint)."""
    return any(k in doc for k in PROCESS_KEYS) or any(
        k in w for w in doc["waypoints"] for k in PROCESS_KEYS)


def process_of_document(doc: dict) -> dict:
    """Per waypoint radii, speeds and roll tolerances, and the tool limits, read from the
    document itself (a waypoint's own value, else the top-level one), not from the parser."""
    top_tol = (doc.get("orientation_tolerance") or {}).get("about_tool_z", 0.0)
    radius, speed, tol = [], [], []
    for w in doc["waypoints"]:
        r = w.get("blend_radius")
        radius.append(doc.get("blend_radius", 0.0) if r is None else r)
        speed.append(w.get("speed") or np.inf)
        t = w.get("orientation_tolerance")
        tol.append(top_tol if t is None else t["about_tool_z"])
    radius[0] = radius[-1] = 0.0
    return {"blend_radius": np.array(radius, float), "speed": np.array(speed, float),
            "roll_tolerance": np.array(tol, float), "tool_limits": doc.get("tool_limits")}


DOCS = {p.name: json.loads(p.read_text()) for p in EXAMPLES}
PROCESS_NAMES = [n for n in NAMES if is_process(DOCS[n])]


def test_the_examples_are_there():
    assert {"square.json", "circle.json", "helix.json", "near_singular.json",
            "sealant_bead.json", "square_tool_up.json"} <= set(NAMES)
    assert {"sealant_bead.json", "square_tool_up.json"} <= set(PROCESS_NAMES)


_PLANS: dict[str, tuple] = {}


def _planned(name: str) -> tuple:
    """(name, the request document, the plan, the independent findings), planned once."""
    if name not in _PLANS:
        doc = DOCS[name]
        req = parse_request(doc)
        traj = plan(req.robot, req.waypoints, start=req.start, options=req.options,
                    limits=req.limits, process=req.process)  # fmt: skip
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
        _PLANS[name] = (name, doc, traj, findings)
    return _PLANS[name]


@pytest.fixture(params=NAMES, ids=NAMES)
def planned(request):
    """(name, the request document, the plan, the independent findings)."""
    return _planned(request.param)


#: Every example and promise, except the path promises of a process path (a blended waypoint is
#: not passed, a free roll turns the orientation about the tool axis): those are judged against
#: the process path by test_process_example_keeps_its_promises.
CASES = [(n, pr) for n in NAMES for pr in PROMISES
         if not (n in PROCESS_NAMES and pr in PATH_PROMISES)]  # fmt: skip


@pytest.mark.parametrize(("name", "promise"), CASES)
def test_example_keeps_the_promise(name, promise):
    _planned(name)[3].raise_failures(promise)


def _process_findings(doc: dict, traj):
    robot = hiika.load_robot(doc["robot"])
    interp = doc.get("interpolation", {})
    start = doc.get("start")
    state = None
    if start is not None:
        state = tuple(np.array(start.get(k, [0.0] * 6), float)
                      for k in ("positions", "velocities", "accelerations"))
    return check_process_plan(
        robot, waypoints_of_request(doc), traj, limits_of_request(robot, doc),
        sample_period=doc.get("sample_period", 0.004), start=state,
        precision=interp.get("precision", PRECISION),
        precision_rotation=interp.get("precision_rotation", PRECISION_ROTATION),
        **process_of_document(doc),
    )


@pytest.mark.parametrize("name", PROCESS_NAMES)
def test_process_example_keeps_its_promises(name):
    _, doc, traj, _ = _planned(name)
    P = _process_findings(doc, traj)
    P.raise_failures()
    # The response's own process figures agree with the independent ones.
    # Tool speed at the inner samples by FK central differences (h = 10 us: off by a h^2 / 6,
    # below 1e-8 m/s for any tool acceleration of these arms).
    robot, h = hiika.load_robot(doc["robot"]), 1e-5
    t = np.asarray(traj.times)[1:-1]
    xp = hiika.forward_kinematics(robot, traj.evaluate(t + h)[0])[:, :3, 3]
    xm = hiika.forward_kinematics(robot, traj.evaluate(t - h)[0])[:, :3, 3]
    v = np.linalg.norm(xp - xm, axis=1) / (2 * h)
    assert np.max(np.abs(np.asarray(traj.tool_speeds)[1:-1] - v)) <= 1e-6
    assert np.max(np.abs(np.angle(np.exp(1j * (traj.waypoint_rolls - P.rolls))))) <= 1e-9
    proc = process_of_document(doc)
    blended = np.flatnonzero(proc["blend_radius"] > 0)
    assert np.all(np.abs(traj.blend_deviations[blended] - P.blend_distance[blended])
                  <= doc.get("interpolation", {}).get("precision", PRECISION))  # fmt: skip
    if np.isfinite(proc["speed"][:-1]).any():
        # A speed-limited path moves at its speed: the tool comes within 1 % of it.
        assert P.max_speed_ratio > 0.99, P.max_speed_ratio


def test_diagnostics_agree_with_the_independent_values(planned):
    name, doc, traj, findings = planned
    robot = hiika.load_robot(doc["robot"])
    if name in PROCESS_NAMES:
        # The deviation it reports is from the process path, not from the waypoint polyline.
        assert traj.diagnostics.max_deviation_position <= PRECISION
        return
    assert_diagnostics_consistent(traj, findings, limits_of_request(robot, doc))


def test_example_moves_and_uses_its_limits(planned):
    """A plan that stood still, or crawled, would keep the limits trivially: each example comes
    within 2 % of a velocity, acceleration or jerk limit on some joint (independent peaks)."""
    _, doc, traj, findings = planned
    assert traj.times[-1] > 0.1
    peaks = [float(findings.dense_peak[name].max()) for name in findings.dense_peak]
    if np.isfinite(process_of_document(doc)["speed"][:-1]).any():
        # The tool speed binds, not the joints: the process test checks it comes within 1 %.
        peaks.append(_process_findings(doc, traj).max_speed_ratio)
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
