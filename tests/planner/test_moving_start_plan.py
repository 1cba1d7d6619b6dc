"""plan() from a moving start (needs plan.py to pass the Start through, see the integration)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiika import forward_kinematics
from planner import InvalidRequest, parse_request, plan
from planner.process import Start

SQUARE = Path(__file__).resolve().parents[2] / "examples" / "square.json"
CHECK = 1e-3  # [s], 1 kHz
TOL = 1e-6  # |value| / limit <= 1 + TOL, as the planner's dense checks


@pytest.fixture(scope="module")
def line():
    """The first side of the paper's square: 6 waypoints 8 mm apart."""
    return parse_request(json.loads(SQUARE.read_text())).waypoints[:6].copy()


@pytest.mark.parametrize("where", ["on_the_path", "off_the_path"])
def test_plan_from_a_moving_start(robot, line, where):
    q0 = plan(robot, line).waypoint_positions[0]
    q = q0 if where == "on_the_path" else q0 + np.array([0.05, -0.04, 0.03, 0.0, 0.02, -0.03])
    v = 0.3 * np.array(robot.v_max) * np.array([1, -1, 0.5, 0, -0.5, 1])
    a = 0.2 * np.array(robot.a_max) * np.array([-1, 0, 1, 0.5, 0, -1])
    start = Start(q, v, a)
    traj = plan(robot, line, start=start)
    lim = traj.limits
    # The first sample is the start state.
    np.testing.assert_array_equal(traj.positions[0], q)
    np.testing.assert_allclose(traj.velocities[0], v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.accelerations[0], a, rtol=0, atol=1e-12)
    for got, want in zip(traj.evaluate(np.array([0.0]))[:3], (q, v, a), strict=True):
        np.testing.assert_allclose(got[0], want, rtol=0, atol=1e-12)
    # An approach first even on the path, then the path through every waypoint (by FK).
    assert traj.approach_duration > 0.0
    T = forward_kinematics(robot, traj.evaluate(traj.waypoint_times)[0])
    np.testing.assert_allclose(T[:, :3, 3], line[:, :3, 3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(T[:, :3, :3], line[:, :3, :3], rtol=0, atol=1e-9)
    # Every limit on 1 kHz samples; jerk by differences of the accelerations; rest at the end.
    t = np.append(np.arange(0.0, traj.times[-1], CHECK), traj.times[-1])
    qs, qd, qdd, _ = traj.evaluate(t)
    assert np.all(qs >= lim.q_min - 1e-9) and np.all(qs <= lim.q_max + 1e-9)
    assert np.max(np.abs(qd) / lim.v_max) <= 1 + TOL
    assert np.max(np.abs(qdd) / lim.a_max) <= 1 + TOL
    assert np.max(np.abs(np.diff(qdd, axis=0)) / (np.diff(t)[:, None] * lim.j_max)) <= 1 + TOL
    np.testing.assert_allclose(traj.velocities[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(traj.accelerations[-1], 0.0, atol=1e-9)
    # The velocities are the derivative of the positions (central differences).
    h = CHECK
    tu = np.arange(h, traj.times[-1] - h, h)
    fd = (traj.evaluate(tu + h)[0] - traj.evaluate(tu - h)[0]) / (2 * h)
    assert np.all(np.abs(fd - traj.evaluate(tu)[1]) <= lim.j_max * h**2 / 6 + 1e-7)


def test_plan_names_a_bad_start_velocity(robot, line):
    q0 = plan(robot, line).waypoint_positions[0]
    v = np.zeros(6)
    v[4] = 1.5 * robot.v_max[4]
    with pytest.raises(InvalidRequest) as err:
        plan(robot, line, start=Start(q0, v, np.zeros(6)))
    assert err.value.loc == ("start", "velocities", 4)
