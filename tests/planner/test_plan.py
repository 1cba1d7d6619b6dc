"""plan(): bad input named by field and request index, start handling, limits, the pipeline.

Every plan that succeeds here is judged by the independent checker of
``tests/trajectory_checks.py`` (limits from differences of positions, waypoints to 1e-10 m and
1e-9 rad, the path within the precision), with the limits computed here from the robot and the
options; the plan's diagnostics are only checked to agree with it.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hiika import forward_kinematics
from planner import (
    DeadlineExceeded,
    Discontinuity,
    InvalidRequest,
    Limits,
    PlanOptions,
    UnreachableWaypoint,
    parse_request,
    plan,
)
from tests.trajectory_checks import (
    PRECISION,
    arm_limits,
    assert_diagnostics_consistent,
    check_trajectory,
)

SQUARE = Path(__file__).resolve().parents[2] / "examples" / "square.json"


def checked(robot, waypoints, traj, *, start=None, options=None, limits=None):
    """The independent findings of a plan; raises on any broken promise.

    ``limits`` are per-request overrides (a ``planner.Limits``); the scale factors come from
    the options, as the README says they apply.
    """
    o = options or PlanOptions()
    lim = arm_limits(
        robot,
        velocity=None if limits is None else limits.v_max,
        acceleration=None if limits is None else limits.a_max,
        jerk=None if limits is None else limits.j_max,
        velocity_scale=o.velocity_scale,
        acceleration_scale=o.acceleration_scale,
        jerk_scale=o.jerk_scale,
    )
    findings = check_trajectory(
        robot, waypoints, traj, lim, sample_period=o.sample_period, start=start,
        precision=o.precision, precision_rotation=o.precision_rotation,
    )  # fmt: skip
    findings.raise_failures()
    assert_diagnostics_consistent(traj, findings, lim)
    return findings


@pytest.fixture(scope="module")
def square():
    return parse_request(json.loads(SQUARE.read_text()))


@pytest.fixture(scope="module")
def line(square):
    """The first side of the square: 6 reachable waypoints 8 mm apart, densified."""
    return square.waypoints[:6].copy()


def test_too_few_waypoints(robot, line):
    with pytest.raises(InvalidRequest) as err:
        plan(robot, line[:1])
    assert err.value.field == "waypoints"
    with pytest.raises(InvalidRequest):
        plan(robot, line[:0], start=robot.home)


def test_one_waypoint_with_a_start(robot, line):
    traj = plan(robot, line[:1], start=robot.home)
    np.testing.assert_array_equal(traj.positions[0], robot.home)
    checked(robot, line[:1], traj, start=robot.home)  # the waypoint to 1e-10 m, 1e-9 rad


@pytest.mark.parametrize(
    "spoil, reason",
    [
        (lambda T: T.__setitem__((1, 3), np.inf), "finite"),
        (lambda T: T.__setitem__((0, 1), 0.3), "orthonormal"),
    ],
)
def test_bad_waypoint_is_named(robot, line, spoil, reason):
    W = line.copy()
    spoil(W[4])
    with pytest.raises(InvalidRequest, match=reason) as err:
        plan(robot, W)
    assert err.value.field == "waypoints[4]" and err.value.index == 4


def test_unreachable_waypoint_names_the_request_index(robot, line):
    W = line.copy()
    W[4, :3, 3] += [2.0, 0.0, 0.0]  # 2 m out of reach
    with pytest.raises(UnreachableWaypoint) as err:
        plan(robot, W)
    # The path from waypoint 3 leaves the workspace on the way to 4: sample index >> 4.
    assert err.value.index == 4 and err.value.loc == ("waypoints", 4)
    assert "between waypoints 3 and 4" in str(err.value)
    with pytest.raises(UnreachableWaypoint) as err:
        plan(robot, W, options=PlanOptions(densify=False))
    assert err.value.index == 4 and "at waypoint 4" in str(err.value)


def test_discontinuity_names_the_request_index(robot, line):
    with pytest.raises(Discontinuity) as err:
        plan(robot, line, options=PlanOptions(jump_threshold=1e-4, densify=False))
    assert err.value.index == 1 and err.value.jump > 1e-4
    assert err.value.joint is not None and f"joint {err.value.joint + 1}" in str(err.value)


def test_limits_must_be_positive(robot, line):
    lim = Limits(robot.q_min, robot.q_max, robot.v_max.copy(), robot.a_max, robot.j_max)
    lim.v_max[1] = 0.0
    with pytest.raises(InvalidRequest) as err:
        plan(robot, line, limits=lim)
    assert err.value.field == "limits.velocity[1]"
    with pytest.raises(InvalidRequest) as err:
        plan(robot, line, options=PlanOptions(jerk_scale=1.5))
    assert err.value.field == "limits.jerk_scale"


def test_start_outside_the_limits(robot, line):
    start = robot.home.copy()
    start[2] = robot.q_max[2] + 0.01
    with pytest.raises(InvalidRequest) as err:
        plan(robot, line, start=start)
    assert err.value.field == "start.positions[2]"
    with pytest.raises(InvalidRequest):
        plan(robot, line, start=np.full(6, np.nan))


def test_deadline(robot, line):
    with pytest.raises(DeadlineExceeded) as err:
        plan(robot, line, options=PlanOptions(deadline=time.monotonic() - 1.0))
    assert err.value.stage == "sampling"


def test_start_on_the_path_needs_no_approach(robot, line):
    first = plan(robot, line)
    checked(robot, line, first)
    traj = plan(robot, line, start=first.waypoint_positions[0])
    assert traj.approach_duration == 0.0
    assert traj.waypoint_times[0] == 0.0
    np.testing.assert_array_equal(traj.positions[0], first.waypoint_positions[0])
    checked(robot, line, traj, start=first.waypoint_positions[0])


def test_start_elsewhere_adds_an_approach_and_anchors_the_branch(robot, line):
    traj = plan(robot, line, start=robot.home)
    assert traj.approach_duration > 0
    np.testing.assert_array_equal(traj.positions[0], robot.home)
    assert traj.waypoint_times[0] == pytest.approx(traj.approach_duration)
    assert np.all(np.abs(traj.velocities[0]) == 0)
    # Through the approach move and the join: limits, derivatives, rest, every waypoint.
    checked(robot, line, traj, start=robot.home)


def test_scaling_slows_the_trajectory_and_holds_the_scaled_limits(robot, line):
    half = PlanOptions(velocity_scale=0.5, acceleration_scale=0.5, jerk_scale=0.5)
    full = plan(robot, line)
    slow = plan(robot, line, options=half)
    assert slow.diagnostics.duration > full.diagnostics.duration
    checked(robot, line, full)
    held = checked(robot, line, slow, options=half)  # the limits halved, computed here
    # The scaled plan is near its (halved) limits, which the unscaled plan breaks.
    assert max(float(p.max()) for p in held.dense_peak.values()) > 0.98
    halved = arm_limits(robot, velocity_scale=0.5, acceleration_scale=0.5, jerk_scale=0.5)
    broken = check_trajectory(robot, line, full, halved, sample_period=0.004)
    assert broken.broken("limits") and max(float(p.max()) for p in broken.dense_peak.values()) > 1.5


def test_request_limits_replace_the_robots(robot, line):
    lim = Limits(robot.q_min, robot.q_max, 0.3 * robot.v_max, robot.a_max, 0.5 * robot.j_max)
    traj = plan(robot, line, limits=lim, options=PlanOptions(acceleration_scale=0.7))
    findings = checked(robot, line, traj, limits=lim, options=PlanOptions(acceleration_scale=0.7))
    assert max(float(p.max()) for p in findings.dense_peak.values()) > 0.98


def test_position_limits_hold_where_a_joint_runs_into_its_limit(robot):
    """Joint 6 ramps up to 1e-7 rad below its upper limit and stays there while the others
    move: an interpolating spline overshoots such a knee (by about 3 mrad here) unless it is
    held inside (README "Planning" 5.: position limits by Bernstein bounds on the path)."""
    s = np.linspace(0.0, 1.0, 16)
    qs = np.array([1.2, 2.0, 1.4, 0.6, -1.2, -0.6]) + s[:, None] * [0.3, 0.2, -0.2, 0.3, 0.3, 0]
    qs[:, 5] = np.minimum(robot.q_max[5] - 1e-7, -0.6 + 1.6 * s)
    W = forward_kinematics(robot, qs)
    for o in (PlanOptions(densify=False), PlanOptions()):
        traj = plan(robot, W, options=o)
        checked(robot, W, traj, options=o)  # positions within the limits on a 50 us grid


def test_rotation_precision_bisects_the_path(robot):
    """One sparse step (1 rad bounds) with the wrist turning 0.6 rad per joint: only the
    rotation precision (1e-3 rad; the position's is 1 m) can make the plan subdivide it, and
    the result is within it (measured independently); with it loose the tool turns about
    0.1 rad off the slerp."""
    q0 = np.array([1.2063, 1.9833, 1.8847, 0.8786, -0.3207, -0.5102])
    q2 = np.array([0.9063, 1.6833, 2.1847, 1.4786, 0.2793, -1.1102])
    W = forward_kinematics(robot, np.stack([q0, q2]))
    sparse = PlanOptions(max_step_translation=1.0, max_step_rotation=1.0, jump_threshold=1.0,
                         precision=1.0)  # fmt: skip
    tight, loose = replace(sparse, precision_rotation=1e-3), replace(sparse, precision_rotation=1.0)
    held = checked(robot, W, plan(robot, W, options=tight), options=tight)
    wide = checked(robot, W, plan(robot, W, options=loose), options=loose)
    assert wide.deviation_rotation > 1e-3 >= held.deviation_rotation


def test_duplicates_and_rotation_in_place(robot, line):
    W = np.concatenate([line[:3], line[2:3], line[3:]])  # waypoint 2 repeated
    traj = plan(robot, W)
    assert traj.waypoint_times[2] == traj.waypoint_times[3]
    assert traj.waypoint_times.shape == (W.shape[0],)
    checked(robot, W, traj)
    R = line[0].copy()
    c, s = np.cos(-0.2), np.sin(-0.2)  # 0.2 rad about the tool's x-axis
    R[:3, :3] = R[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    spin = plan(robot, np.stack([line[0], R]))
    findings = checked(robot, np.stack([line[0], R]), spin)
    assert findings.deviation_position <= PRECISION  # the tool turns in place


def test_precision_bisection_tightens_the_corner(robot, square):
    o = square.options
    loose_o = replace(o, precision=1.0, precision_rotation=1.0)
    tight = plan(robot, square.waypoints, options=o)
    loose = plan(robot, square.waypoints, options=loose_o)
    assert tight.diagnostics.path_samples > loose.diagnostics.path_samples == 100
    held = checked(robot, square.waypoints, tight, options=o)  # within 1 mm of the path
    # Without the bisection the corners are cut: by more than the 1 mm precision (measured
    # independently; the loose plan keeps its own 1 m precision).
    wide = checked(robot, square.waypoints, loose, options=loose_o)
    assert wide.deviation_position > PRECISION > held.deviation_position


def test_diagnostics(robot, square):
    traj = plan(robot, square.waypoints, options=square.options)
    d = traj.diagnostics
    assert set(d.stage_times) == {"sampling", "ik", "selection", "precision", "toppra", "jerk",
                                 "approach", "output"}
    assert all(v >= 0 for v in d.stage_times.values())
    assert d.duration == traj.times[-1]
    assert d.duration_ratio == pytest.approx(d.duration / d.time_optimal_duration)
    # Consistent with the independent findings: utilisation is the samples' peak, the reported
    # deviation at least the checker's on the same samples (and the promise: within 1 mm).
    findings = checked(robot, square.waypoints, traj, options=square.options)
    assert findings.sampled_deviation_position > 0
    assert d.max_deviation_position <= PRECISION
    # The branches are IK slots, and the checker found each waypoint's joint vector in its slot.
    assert traj.branches.shape == (100,) and np.all((traj.branches >= 0) & (traj.branches < 8))
