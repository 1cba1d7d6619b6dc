"""Tool speed and acceleration limits in the time parameterisation (planner.tool_limits).

Every check is made on the output by forward kinematics: tool speeds from finite differences of
the FK positions of 1 kHz samples, accelerations from second differences, angular speeds from
the rotation between consecutive samples; never from the planner's own numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

import hiika
from planner.process import Process, ToolLimits
from planner.timing import time_parameterize
from planner.tool_limits import ToolConstraint, requested_speeds, segment_speeds
from planner.types import InvalidRequest, Limits, TimingError
from tests.planner.test_timing import check_trajectory

PERIOD = 1e-3  # [s], the check grid's rate
SPEED_TOL = 1e-3  # tool speed <= limit (1 + SPEED_TOL)
LINE_LENGTH = 0.3  # [m]
N_SAMPLES = 61  # joint samples on the line, 5 mm apart

# The first corner of the paper's square (examples/square.json), and a direction from it that
# the arm can follow for 30 cm within its joint limits on one branch.
START_POSITION = np.array([-0.2699372562, -0.3649948477, -0.479064836])
START_QUATERNION = (0.7349212685, 0.3383390035, -0.0279423506, 0.5870576401)  # w, x, y, z
DIRECTION = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)


@pytest.fixture(scope="module")
def arm() -> hiika.Robot:
    """The paper's arm."""
    return hiika.load_robot("paper-arm")


@pytest.fixture(scope="module")
def limits(arm) -> Limits:
    """The arm's joint limits."""
    return Limits(arm.q_min, arm.q_max, arm.v_max, arm.a_max, arm.j_max)


@pytest.fixture(scope="module")
def fk(arm):
    """Tool poses of joint vectors (k, 6) -> (k, 4, 4)."""
    return lambda q: hiika.forward_kinematics(arm, q)


@pytest.fixture(scope="module")
def line(arm) -> np.ndarray:
    """Joint samples (61, 6) of a 30 cm straight tool line at a fixed orientation: the IK branch
    that is within the limits at every sample and moves continuously."""
    w, x, y, z = (np.array([c]) for c in START_QUATERNION)
    T0 = np.eye(4)
    T0[:3, :3] = hiika.quaternions_to_matrices(w, x, y, z)[0]
    T0[:3, 3] = START_POSITION
    lam = np.linspace(0.0, LINE_LENGTH, N_SAMPLES)
    T = np.repeat(T0[None], N_SAMPLES, axis=0)
    T[:, :3, 3] += lam[:, None] * DIRECTION
    res = hiika.solve_ik(arm, T, method="analytic")
    slots = [b for b in range(hiika.N_SLOTS) if res.within_limits[:, b].all()
             and np.max(np.abs(np.diff(res.q[:, b], axis=0))) < 0.1]  # fmt: skip
    assert slots, "no continuous in-limit branch along the test line"
    return res.q[:, slots[0]]


def samples(tp, period: float = PERIOD) -> tuple[np.ndarray, np.ndarray]:
    """Times (k,) at ``period`` with the exact end, and joint positions (k, 6) there."""
    t = np.append(np.arange(0.0, tp.duration, period), tp.duration)
    return t, tp.evaluate(t)[0]


def fd_speeds(fk, q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool point speed between consecutive samples (k - 1,) [m/s], and the positions (k, 3)."""
    p = fk(q)[:, :3, 3]
    return np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t), p


def fd_angular_speeds(fk, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rotation angle between consecutive samples over their spacing (k - 1,) [rad/s]."""
    R = fk(q)[:, :3, :3]
    rel = np.einsum("nji,njk->nik", R[:-1], R[1:])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return np.arccos(cos) / np.diff(t)


def along_line(p: np.ndarray) -> np.ndarray:
    """Distance along the test line of tool positions p (k, 3) [m]."""
    return (p - START_POSITION) @ DIRECTION


def test_line_cruises_at_a_reachable_speed(line, limits, fk):
    speed = 0.05
    tool = ToolConstraint(fk, np.full(N_SAMPLES - 1, speed))
    tp = time_parameterize(line, limits, tool=tool)
    check_trajectory(tp, line, limits)  # every joint limit on 2 kHz samples, rest, waypoints
    t, q = samples(tp)
    v, p = fd_speeds(fk, q, t)
    assert v.max() <= speed * (1.0 + SPEED_TOL)
    # The tool moves the whole line, so its mean speed is at most the limit: a lower bound on
    # the duration from physics alone.
    assert tp.duration >= LINE_LENGTH / speed
    cruise = np.sum(np.diff(t)[v >= 0.99 * speed]) / tp.duration
    assert cruise > 0.7
    # The tool stays on the line (the joint path interpolates exact IK samples 5 mm apart).
    off = p - START_POSITION - np.outer(along_line(p), DIRECTION)
    assert np.max(np.linalg.norm(off, axis=1)) < 1e-3


@pytest.mark.parametrize("exact", ["all", "third"])
def test_interval_speed_limits_hold_per_interval(line, limits, fk, exact):
    # Three pieces: fast, slow, medium; the slow middle must be entered already slowed down.
    per_interval = np.full(N_SAMPLES - 1, 0.12)
    per_interval[20:40] = 0.04
    per_interval[40:] = 0.08
    # "third": every third sample passed (the boundaries at 20 and 40 not), the path through
    # them stays near the line.
    mask = None if exact == "all" else np.arange(N_SAMPLES) % 3 == 0
    tp = time_parameterize(line, limits, tool=ToolConstraint(fk, per_interval), exact=mask)
    t, q = samples(tp)
    v, p = fd_speeds(fk, q, t)
    # The interval of each sample from its position along the line (waypoint i at i * 5 mm);
    # a difference between two samples may use the larger limit of their intervals.
    step = LINE_LENGTH / (N_SAMPLES - 1)
    interval = np.clip(np.floor(along_line(p) / step), 0, N_SAMPLES - 2).astype(int)
    allowed = np.maximum(per_interval[interval[:-1]], per_interval[interval[1:]])
    assert np.all(v <= allowed * (1.0 + SPEED_TOL))
    # Each piece reaches its own limit (no piece is held to its neighbour's).
    for lo, hi, speed in ((0, 20, 0.12), (20, 40, 0.04), (40, 60, 0.08)):
        inside = (interval[:-1] >= lo) & (interval[1:] < hi)
        assert v[inside].max() >= 0.99 * speed


def test_unreachable_speed_names_a_joint_limit(line, limits, fk):
    requested = np.array([0.1, 5.0])
    interval_segment = np.repeat([0, 1], (N_SAMPLES - 1) // 2)
    tool = ToolConstraint(fk, requested[interval_segment])
    tp = time_parameterize(line, limits, tool=tool)
    t, q = samples(tp)
    v, p = fd_speeds(fk, q, t)
    assert v.max() <= 5.0  # trivially: the arm cannot go that fast
    report = segment_speeds(tp, fk, interval_segment, requested, limits, tool=tool)
    assert [r.segment for r in report] == [0, 1]
    first, second = report
    in_first = along_line(p[1:]) <= LINE_LENGTH / 2
    # Segment 0 reaches its request, and the report agrees with the FK differences.
    assert first.requested == 0.1 and first.limited_by is None
    assert abs(first.reached - v[in_first].max()) <= 0.01 * first.reached
    assert first.reached >= 0.99 * 0.1
    # Segment 1 does not, and names the joint limit that held it.
    assert second.requested == 5.0 and second.reached < 5.0
    assert abs(second.reached - v[~in_first].max()) <= 0.01 * second.reached
    assert second.limited_by in ("velocity", "acceleration", "jerk")
    assert second.joint is not None
    # That joint is at that limit on segment 1, by finite differences of its positions.
    order = ("velocity", "acceleration", "jerk").index(second.limited_by) + 1
    seg_t = t[1:][~in_first]
    span = (t >= seg_t.min() - 0.05) & (t <= seg_t.max())
    values = q[span, second.joint]
    for _ in range(order):
        values = np.diff(values) / PERIOD
    bound = (limits.v_max, limits.a_max, limits.j_max)[order - 1][second.joint]
    assert np.max(np.abs(values)) >= 0.95 * bound


def test_linear_acceleration_limit_holds(line, limits, fk):
    speed, accel = 0.2, 0.1
    free = time_parameterize(line, limits, tool=ToolConstraint(fk, np.full(N_SAMPLES - 1, speed)))
    tool = ToolConstraint(fk, np.full(N_SAMPLES - 1, speed), linear_acceleration=accel)
    tp = time_parameterize(line, limits, tool=tool)
    check_trajectory(tp, line, limits)
    t, q = samples(tp)
    p = fk(q)[:, :3, 3]
    a = np.linalg.norm(p[2:] - 2.0 * p[1:-1] + p[:-2], axis=1) / PERIOD**2
    # The polygon inscribed in the acceleration disc is never beyond the limit ...
    assert a.max() <= accel * (1.0 + SPEED_TOL)
    # ... and gives away at most 1 - cos(pi / 16) of it, so the limit binds: the plan is
    # slower than without it, and comes near the limit.
    assert a.max() >= 0.95 * accel
    assert tp.duration > free.duration
    # Speed-up from rest to v at most `accel` takes v / accel: a physical lower bound.
    v, _ = fd_speeds(fk, q, t)
    assert t[np.argmax(v)] >= v.max() / accel * 0.999
    report = segment_speeds(tp, fk, np.zeros(N_SAMPLES - 1, dtype=int), [speed], limits,
                            tool=tool)  # fmt: skip
    if report[0].reached < 0.99 * speed:
        assert report[0].limited_by == "linear_acceleration" and report[0].joint is None


@pytest.fixture(scope="module")
def roll_path(arm, line) -> np.ndarray:
    """A joint path that turns the tool about the last joint's axis by 1.5 rad, (31, 6), from
    the middle of the test line, in whichever sense stays within the limits."""
    qs = np.repeat(line[N_SAMPLES // 2][None], 31, axis=0)
    for sense in (1.0, -1.0):
        turned = qs.copy()
        turned[:, 5] += sense * np.linspace(0.0, 1.5, 31)
        if np.all((turned >= arm.q_min) & (turned <= arm.q_max)):
            return turned
    raise AssertionError("the last joint cannot turn 1.5 rad from the middle of the line")


def test_angular_limits_hold(roll_path, limits, fk):
    omega, alpha = 0.5, 0.8
    tool = ToolConstraint(fk, None, angular_speed=omega, angular_acceleration=alpha)
    tp = time_parameterize(roll_path, limits, tool=tool)
    check_trajectory(tp, roll_path, limits)
    t, q = samples(tp)
    w = fd_angular_speeds(fk, q, t)
    assert w.max() <= omega * (1.0 + SPEED_TOL)
    assert w.max() >= 0.99 * omega  # 1.5 rad is long enough to cruise
    # The rotation is about one fixed axis: its angle from the start, twice differenced.
    R = fk(q)[:, :3, :3]
    rel = np.einsum("ji,njk->nik", R[0], R)
    angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
    dd = (angle[2:] - 2.0 * angle[1:-1] + angle[:-2]) / PERIOD**2
    assert np.max(np.abs(dd[:-1])) <= alpha * (1.0 + SPEED_TOL)
    assert tp.duration >= 1.5 / omega


def test_no_tool_limit_changes_nothing(line, limits, fk):
    base = time_parameterize(line, limits)
    same = time_parameterize(line, limits, tool=None)
    unlimited = time_parameterize(line, limits, tool=ToolConstraint(fk, np.full(N_SAMPLES - 1,
                                                                                np.inf)))
    for other in (same, unlimited):
        assert other.duration == base.duration
        np.testing.assert_array_equal(other.times, base.times)
        for name in ("positions", "velocities", "accelerations", "jerks", "waypoint_times"):
            np.testing.assert_array_equal(getattr(other, name), getattr(base, name))
    # A limit far above what the joints allow (the line peaks near 0.6 m/s) costs nothing.
    v, _ = fd_speeds(fk, *samples(base)[::-1])
    generous = time_parameterize(line, limits, tool=ToolConstraint(fk, np.full(N_SAMPLES - 1,
                                                                               5.0 * v.max())))
    assert generous.duration == pytest.approx(base.duration, rel=1e-9)


def test_from_process_takes_the_smaller_speed(fk):
    process = Process(np.zeros(3), np.array([0.2, 0.05, np.inf]), np.zeros(3),
                      ToolLimits(linear_speed=0.1, angular_speed=0.4))  # fmt: skip
    tool = ToolConstraint.from_process(fk, process, np.array([0, 0, 1, 1, 1]))
    np.testing.assert_array_equal(tool.linear_speed, [0.1, 0.1, 0.05, 0.05, 0.05])
    assert tool.angular_speed == 0.4 and tool.linear_acceleration is None
    np.testing.assert_array_equal(requested_speeds(process), [0.1, 0.05])


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"linear_speed": np.array([0.1, 0.0])}, "linear_speed"),
    ({"linear_speed": np.array([np.nan, 0.1])}, "linear_speed"),
    ({"angular_speed": -1.0}, "angular_speed"),
    ({"linear_acceleration": np.inf}, "linear_acceleration"),
    ({"angular_acceleration": np.nan}, "angular_acceleration"),
])  # fmt: skip
def test_bad_tool_limits_are_named(fk, kwargs, field):
    with pytest.raises(InvalidRequest) as err:
        ToolConstraint(fk, **kwargs)
    assert err.value.loc == ("tool_limits", field)


def test_interval_speeds_of_the_wrong_length_are_refused(line, limits, fk):
    with pytest.raises(TimingError, match="linear_speed"):
        time_parameterize(line, limits, tool=ToolConstraint(fk, np.full(N_SAMPLES, 0.1)))


def test_a_speed_that_would_take_hours_is_refused(line, limits, fk):
    # 30 cm at 10 um/s: 30,000 s, refused before the time law's check grid is built.
    with pytest.raises(TimingError, match="more than") as err:
        time_parameterize(line, limits, tool=ToolConstraint(fk, np.full(N_SAMPLES - 1, 1e-5)))
    assert err.value.stage == "toppra"
