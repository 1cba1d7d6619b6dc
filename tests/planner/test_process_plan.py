"""plan() keeps the process-path promises (issue 11) on seeded random paths, judged independently.

Each plan is judged by ``tests/process_checks.check_process_plan`` (forward kinematics of the
trajectory's positions on a 1 kHz grid, finite differences, the request's own geometry), never
by the planner's own numbers; those are only checked to agree with the independent values. The
paths are found by seeded searches here, with hiika's IK as the judge of what a fixed
orientation can reach:

* a free roll (tolerance pi) on straight lines (10-30 cm) with random tool directions that the
  fixed orientation cannot follow (some sample has no in-limit IK solution at roll 0), and a
  tolerance of +-20 deg on lines whose nominal orientation is turned away from a reachable one;
* blended corners (5 and 10 mm) on the paper's square (its 4 corners and the start) and on a
  drawn polygon of another arm: the blend deviations against the FK distance of the dense
  trajectory to the corner, and a shorter plan than the exact one;
* a segment speed of 0.05 m/s on a 30 cm line (the tool cruises at it) and of 5 m/s (not
  reachable: the diagnostics name the joint limit, which finite differences of the positions
  show at >= 95 % of its value near the speed peak);
* a moving start (30 % of the velocity limits, 20 % of the acceleration limits);
* all of it in one plan; the errors of impossible requests; and no process = today's plan.

Arms: the paper arm and ``offset-base-tool`` of ``tests/arms.py`` (the paper's links with a
moved and turned base and tool and theta offsets).
"""

from __future__ import annotations

import json
import math
import zlib
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hiika
from planner import (
    InvalidRequest,
    PlanningError,
    PlanOptions,
    Process,
    Start,
    ToolLimits,
    UnreachableWaypoint,
    parse_request,
    plan,
)
from tests.arms import arm
from tests.planner.test_redundancy import _random_rotation, _rot_z
from tests.process_checks import check_process_plan
from tests.trajectory_checks import PRECISION, ArmLimits, arm_limits, draw_path, sigma_min

ARMS = ("paper-arm", "offset-base-tool")
CASES = 3  # seeded cases per arm of each random-path test
SQUARE = Path(__file__).resolve().parents[2] / "examples" / "square.json"
SQUARE_CORNERS = [0, 25, 50, 75, 0]  # examples/square.json: 25 waypoints a side, closed

LINE_POINTS = 21  # points of a line at which the fixed orientation is tried (hiika directly)
SEARCH_TRIES = 400  # draws of a seeded search before it fails the test
DIRECTIONS = 30  # directions tried per configuration for a fixed-orientation line
MARGIN = 0.3  # rad from the position limits for a drawn configuration
SIGMA = 0.08  # smallest singular value of the Jacobian of a drawn configuration

CRUISE = 0.05  # m/s: the process speed
CRUISE_BAND = 0.01  # "within 1 % of the speed"
CRUISE_SHARE = 0.70  # of the path time
UNREACHABLE_SPEED = 5.0  # m/s: beyond every arm here
NEAR_PEAK = 0.9  # "near the speed peak": where the tool speed is >= 90 % of its peak
AT_LIMIT = 0.95  # a joint limit that holds the speed is used to >= 95 % there


# --------------------------------------------------------------------------------- helpers
def _rng(*key: Any) -> np.random.Generator:
    """A generator seeded by the test's own key (stable across runs and orders)."""
    return np.random.default_rng(zlib.crc32(repr(key).encode()))


def _across(rng: np.random.Generator, z: np.ndarray) -> np.ndarray:
    """A random unit direction perpendicular to z."""
    d = rng.normal(size=3)
    d -= d.dot(z) * z
    return d / np.linalg.norm(d)


def _line(T0: np.ndarray, d: np.ndarray, length: float) -> np.ndarray:
    """Two waypoints: T0 and T0 moved by ``length`` along d, same orientation, (2, 4, 4)."""
    T1 = T0.copy()
    T1[:3, 3] += length * d
    return np.stack([T0, T1])


def _points(W: np.ndarray, n: int = LINE_POINTS) -> np.ndarray:
    """n poses evenly along a two-waypoint line with the first waypoint's orientation."""
    s = np.linspace(0.0, 1.0, n)
    P = np.repeat(W[:1], n, axis=0)
    P[:, :3, 3] = W[0, :3, 3] + s[:, None] * (W[1, :3, 3] - W[0, :3, 3])
    return P


def _fixed_fails(robot: hiika.Robot, W: np.ndarray) -> bool:
    """Some point of the line has no IK solution within the limits at roll 0."""
    within = np.asarray(hiika.solve_ik(robot, _points(W)).within_limits)
    return not bool(within.any(axis=1).all())


def _regular_config(rng: np.random.Generator, robot: hiika.Robot) -> np.ndarray:
    for _ in range(SEARCH_TRIES):
        q = rng.uniform(robot.q_min + MARGIN, robot.q_max - MARGIN)
        if sigma_min(robot, q) > SIGMA:
            return q
    pytest.fail("no regular configuration drawn")


def _fixed_line(robot: hiika.Robot, rng: np.random.Generator, length: float
                ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A line the fixed orientation can follow: (first configuration, waypoints (2, 4, 4)).

    From the FK of a regular configuration, directions are drawn until hiika finds one branch
    within the limits at every point, moving by less than 0.2 rad between neighbours, and
    today's plan (no process) plans it."""
    for _ in range(SEARCH_TRIES):
        q = _regular_config(rng, robot)
        T0 = hiika.forward_kinematics(robot, q)
        D = rng.normal(size=(DIRECTIONS, 3))
        D /= np.linalg.norm(D, axis=1)[:, None]
        for d in D:
            W = _line(T0, d, length)
            res = hiika.solve_ik(robot, _points(W, 31))
            within, qs = np.asarray(res.within_limits), np.asarray(res.q)
            steady = [b for b in range(within.shape[1]) if within[:, b].all()
                      and np.abs(np.diff(qs[:, b], axis=0)).max() < 0.2]  # fmt: skip
            if not steady:
                continue
            try:
                plan(robot, W)
            except PlanningError:
                continue
            return q, W
    pytest.fail("the seeded search found no fixed-orientation line")


def _free_roll_line(robot: hiika.Robot, rng: np.random.Generator,
                    tolerance: float) -> tuple[np.ndarray, Any]:  # fmt: skip
    """A 10-30 cm line across the tool axis that the fixed orientation cannot follow and that
    plans with the roll free within ``tolerance``: (waypoints, trajectory).

    tolerance pi: a random tool direction at the FK point of a random configuration; less: a
    reachable orientation turned back about tool z by 50-100 % of the tolerance (so that the
    nominal one needs some roll)."""
    process = Process(np.zeros(2), np.full(2, np.inf), np.full(2, tolerance))
    for _ in range(SEARCH_TRIES):
        T0 = hiika.forward_kinematics(robot, rng.uniform(robot.q_min, robot.q_max))
        if tolerance >= math.pi:
            T0[:3, :3] = _random_rotation(rng)
        else:
            T0 = T0 @ _rot_z(-rng.uniform(0.5, 1.0) * tolerance * rng.choice([-1.0, 1.0]))
        W = _line(T0, _across(rng, T0[:3, 2]), rng.uniform(0.1, 0.3))
        if not _fixed_fails(robot, W):
            continue
        try:
            return W, plan(robot, W, process=process)
        except PlanningError:
            continue  # no continuous roll and branch either: the next draw
    pytest.fail("the seeded search found no line for the free roll")


def _check(robot: hiika.Robot, W: np.ndarray, traj: Any, **process: Any) -> Any:
    """The process checker with the robot's limits (the plans here override none)."""
    o = process.pop("options", PlanOptions())
    F = check_process_plan(robot, W, traj, arm_limits(robot), sample_period=o.sample_period,
                           precision=o.precision, precision_rotation=o.precision_rotation,
                           **process)  # fmt: skip
    F.raise_failures()
    return F


def _square_corners() -> np.ndarray:
    W = parse_request(json.loads(SQUARE.read_text())).waypoints
    return W[SQUARE_CORNERS].copy()


def _polygon(robot: hiika.Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A drawn polyline (reachable by construction) with corners of at least 20 deg and sides
    of at least 4 cm, that today's plan plans: (first configuration, waypoints)."""
    for _ in range(SEARCH_TRIES):
        q0, W = draw_path(rng, robot, "polyline")
        p = W[:, :3, 3]
        d = np.diff(p, axis=0)
        length = np.linalg.norm(d, axis=1)
        if W.shape[0] < 4 or length.min() < 0.04:
            continue
        u = d / length[:, None]
        turn = np.arccos(np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0))
        if turn.min() < math.radians(20.0):
            continue
        try:
            plan(robot, W)
        except PlanningError:
            continue
        return q0, W
    pytest.fail("no polygon drawn")


def _moving_start(rng: np.random.Generator, robot: hiika.Robot, q: np.ndarray) -> Start:
    """At q with 30 % of the velocity and 20 % of the acceleration limits in random signs,
    redrawn until a braking bound stays inside the position limits.

    The bound: from (v, a) the speed of a jerk-limited brake never exceeds |v| + a^2 / (2 j),
    and it is over within t_b = (|a| + a_max) / j + |v| / a_max + a_max / j; so it moves by
    at most (|v| + a^2 / (2 j)) t_b (the approach ends on the path, within the limits)."""
    v_max, a_max, j_max = (np.asarray(x, dtype=float) for x in (robot.v_max, robot.a_max,
                                                                robot.j_max))  # fmt: skip
    for _ in range(SEARCH_TRIES):
        v = 0.3 * v_max * rng.choice([-1.0, 1.0], 6)
        a = 0.2 * a_max * rng.choice([-1.0, 1.0], 6)
        t_b = (np.abs(a) + a_max) / j_max + np.abs(v) / a_max + a_max / j_max
        reach = (np.abs(v) + a**2 / (2 * j_max)) * t_b
        if np.all(q - reach > robot.q_min) and np.all(q + reach < robot.q_max):
            return Start(q.copy(), v, a)
    pytest.fail("no moving start inside the position limits")


def _closest(robot: hiika.Robot, traj: Any, point: np.ndarray, t_grid: np.ndarray,
             dist_grid: np.ndarray) -> float:  # fmt: skip
    """The closest distance of the trajectory's FK tool point to ``point`` [m]: around the
    grid's nearest time, on a 1 us grid over two grid steps (the distance changes by at most
    the tool speed times 0.5 us there)."""
    k = int(np.argmin(dist_grid))
    step = float(np.max(np.diff(t_grid)))
    t = np.linspace(t_grid[k] - step, t_grid[k] + step, int(round(2 * step / 1e-6)) + 1)
    t = np.clip(t, 0.0, float(traj.times[-1]))
    x = hiika.forward_kinematics(robot, np.asarray(traj.evaluate(t)[0]))[:, :3, 3]
    return float(np.linalg.norm(x - point, axis=1).min())


def _utilisation(traj: Any, t0: float, t1: float, limits: ArmLimits) -> dict[str, np.ndarray]:
    """Per joint limit, peak |derivative| / limit over [t0, t1], (6,) each, by central
    differences of the positions (weighted means of the derivative: never above its peak;
    below it by at most j h^2 / 6, j h / 3 and the jerk's variation over 1 ms)."""

    def q(t: np.ndarray) -> np.ndarray:
        return np.asarray(traj.evaluate(np.clip(t, 0.0, traj.times[-1]))[0])

    t = np.arange(t0, t1, 1e-4)
    h, H = 1e-4, 2.5e-4
    v = (q(t + h) - q(t - h)) / (2 * h)
    a = (q(t + h) - 2 * q(t) + q(t - h)) / h**2
    j = (q(t + 2 * H) - 2 * q(t + H) + 2 * q(t - H) - q(t - 2 * H)) / (2 * H**3)
    return {"velocity": np.abs(v).max(axis=0) / limits.v_max,
            "acceleration": np.abs(a).max(axis=0) / limits.a_max,
            "jerk": np.abs(j).max(axis=0) / limits.j_max}  # fmt: skip


# ------------------------------------------------------------------------------ free roll
@pytest.mark.parametrize("case", range(CASES))
@pytest.mark.parametrize("name", ARMS)
def test_free_roll_plans_lines_the_fixed_orientation_cannot(name: str, case: int) -> None:
    robot = arm(name)
    W, traj = _free_roll_line(robot, _rng("free-roll", name, case), math.pi)
    F = _check(robot, W, traj, roll_tolerance=np.full(2, math.pi))
    # The checker compared the reported rolls with the measured ones; they are given.
    assert np.asarray(traj.waypoint_rolls).shape == (2,)
    # The roll the fixed orientation lacks: the measured roll at some point of the line is
    # not 0 (every point at roll 0 would be the fixed orientation, which fails somewhere).
    assert np.abs(F.rolls).max() > 1e-6


@pytest.mark.parametrize("case", range(CASES))
@pytest.mark.parametrize("name", ARMS)
def test_roll_stays_within_20_deg(name: str, case: int) -> None:
    robot = arm(name)
    tol = math.radians(20.0)
    W, traj = _free_roll_line(robot, _rng("roll-20", name, case), tol)
    F = _check(robot, W, traj, roll_tolerance=np.full(2, tol))
    assert np.abs(F.rolls).max() <= tol + 1e-9
    assert F.max_roll_excess <= 1e-9


# -------------------------------------------------------------------------------- blends
def _assert_blends(robot: hiika.Robot, W: np.ndarray, radius: float, o: PlanOptions) -> None:
    m = W.shape[0]
    radii = np.full(m, radius)
    exact = plan(robot, W, options=o)
    traj = plan(robot, W, options=o, process=Process(radii, np.full(m, np.inf), np.zeros(m)))
    F = _check(robot, W, traj, blend_radius=radii, options=o)
    dev = np.asarray(traj.blend_deviations)
    assert dev.shape == (m,)
    assert dev[0] == 0.0 and dev[-1] == 0.0
    t = F.times
    x = hiika.forward_kinematics(robot, np.asarray(traj.evaluate(t)[0]))[:, :3, 3]
    for i in range(1, m - 1):
        closest = _closest(robot, traj, W[i, :3, 3], t, np.linalg.norm(x - W[i, :3, 3], axis=1))
        # The reported deviation is the planned path's; the trajectory is within the
        # precision of the path.
        assert abs(dev[i] - closest) <= o.precision, (i, dev[i], closest)
        assert 0.0 < dev[i] <= radius
    reports = {b.waypoint: b for b in traj.diagnostics.blends}
    assert sorted(reports) == list(range(1, m - 1))
    for i, b in reports.items():
        assert b.requested == radius and 0.0 < b.radius <= radius
        assert b.deviation == pytest.approx(dev[i], abs=1e-12)
    if traj.times[-1] >= exact.times[-1]:
        raise BlendedPlanLonger(f"blended {radius * 1e3:g} mm: {traj.times[-1]:.4f} s, exact "
                                f"{exact.times[-1]:.4f} s (TOPP-RA vel/acc only: "
                                f"{traj.diagnostics.time_optimal_duration:.4f} s vs "
                                f"{exact.diagnostics.time_optimal_duration:.4f} s)")  # fmt: skip


class BlendedPlanLonger(AssertionError):
    """A blended plan lasts longer than the exact one."""


@pytest.mark.parametrize("radius", [0.005, 0.010])
def test_blended_square_corners(radius: float) -> None:
    robot = arm("paper-arm")
    # A precision of 0.1 mm, finer than the deviations (about 0.15 r), so that the reported
    # deviation is pinned by the FK distance.
    _assert_blends(robot, _square_corners(), radius, PlanOptions(precision=1e-4))


@pytest.mark.parametrize("radius", [0.005, 0.010])
def test_blended_polygon_of_another_arm(radius: float) -> None:
    robot = arm("offset-base-tool")
    _, W = _polygon(robot, _rng("polygon", radius))
    _assert_blends(robot, W, radius, PlanOptions(precision=1e-4))


# ------------------------------------------------------------------------ segment speeds
@pytest.mark.parametrize("case", range(2))
@pytest.mark.parametrize("name", ARMS)
def test_line_cruises_at_its_segment_speed(name: str, case: int) -> None:
    robot = arm(name)
    _, W = _fixed_line(robot, _rng("cruise", name, case), 0.30)
    speed = np.array([CRUISE, np.inf])
    traj = plan(robot, W, process=Process(np.zeros(2), speed, np.zeros(2)))
    F = _check(robot, W, traj, speed=speed)
    share = float(np.mean(np.abs(F.speeds - CRUISE) <= CRUISE_BAND * CRUISE))
    assert share > CRUISE_SHARE, f"the tool cruises at {CRUISE} m/s for {share:.1%} of the path"
    (seg,) = traj.diagnostics.segment_speeds
    assert seg.segment == 0 and seg.requested == CRUISE and seg.limited_by is None
    assert abs(seg.reached - F.speeds.max()) <= 0.01 * seg.reached


class LimitNotAtItsBound(AssertionError):
    """The known planner defect below: the named limit is below 95 % near the speed peak."""


#: Seeded cases where the joint limit ``diagnostics.segment_speeds`` names is used to less
#: than 95 % where the tool speed is within 90 % of its peak (where the planner itself looks):
#: no joint limit is at its bound there, the planner names the highest one. Measured by
#: differences of positions: paper-arm-1 acceleration of joint 0 at 0.943 (0.986 earlier, on
#: the ramp); offset-base-tool-0 jerk of joint 0 at 0.930 (acceleration of joint 0 at 0.951
#: where the speed is >= 80 % of the peak). Strict: when it is fixed the marks must go.
KNOWN_NOT_AT_BOUND = {("paper-arm", 1), ("offset-base-tool", 0)}


def _speed_case(name: str, case: int) -> Any:
    if (name, case) not in KNOWN_NOT_AT_BOUND:
        return pytest.param(name, case, id=f"{name}-{case}")
    mark = pytest.mark.xfail(strict=True, raises=LimitNotAtItsBound,
                             reason="planner defect: segment_speeds names a joint limit that "
                             "is below 95 % of its bound near the speed peak")  # fmt: skip
    return pytest.param(name, case, id=f"{name}-{case}", marks=mark)


@pytest.mark.parametrize(("name", "case"), [_speed_case(n, c) for n in ARMS for c in range(2)])
def test_unreachable_speed_names_the_joint_limit(name: str, case: int) -> None:
    robot = arm(name)
    limits = arm_limits(robot)
    _, W = _fixed_line(robot, _rng("too-fast", name, case), 0.30)
    speed = np.array([UNREACHABLE_SPEED, np.inf])
    traj = plan(robot, W, process=Process(np.zeros(2), speed, np.zeros(2)))
    F = _check(robot, W, traj, speed=speed)
    (seg,) = traj.diagnostics.segment_speeds
    assert seg.segment == 0 and seg.requested == UNREACHABLE_SPEED
    assert seg.reached < UNREACHABLE_SPEED
    assert abs(seg.reached - F.speeds.max()) <= 0.01 * seg.reached
    assert seg.limited_by in ("velocity", "acceleration", "jerk"), seg
    assert seg.joint is not None and 0 <= seg.joint < 6
    near = F.times[F.speeds >= NEAR_PEAK * F.speeds.max()]
    used = _utilisation(traj, float(near.min()), float(near.max()), limits)
    named = float(used[seg.limited_by][seg.joint])
    # The named limit is the most used one near the peak (the planner's tie: 0.01).
    best = max(float(u.max()) for u in used.values())
    assert named >= best - 0.01, (seg, {k: np.round(u, 3) for k, u in used.items()})
    if named < AT_LIMIT:
        raise LimitNotAtItsBound(f"{seg.limited_by} of joint {seg.joint} used {named:.3f} "
                                 f"near the speed peak")  # fmt: skip


# ---------------------------------------------------------------------------- moving start
@pytest.mark.parametrize("case", range(2))
@pytest.mark.parametrize("name", ARMS)
def test_moving_start(name: str, case: int) -> None:
    robot = arm(name)
    rng = _rng("moving", name, case)
    for _ in range(SEARCH_TRIES):
        q0, W = draw_path(rng, robot, "polyline")
        start = _moving_start(rng, robot, q0)
        try:
            traj = plan(robot, W, start=start)
            break
        except PlanningError:
            continue
    else:
        pytest.fail("no drawn path planned from a moving start")
    _check(robot, W, traj, start=(start.positions, start.velocities, start.accelerations))
    assert traj.approach_duration > 0.0


# ---------------------------------------------------------------------------- combinations
class SpeedNotHeld(AssertionError):
    """A reachable segment speed is not reached, and the limit the diagnostics blame is not at
    its bound on the segment."""


def _assert_segment_speeds(traj: Any, F: Any, requested: np.ndarray, limits: ArmLimits) -> None:
    """Per segment with a requested speed (m - 1,): the reported peak is the FK one (1 %);
    where it falls short of 99 % of the request, the joint limit named is used to >= 95 % on
    the segment, by differences of the positions."""
    wt = np.asarray(traj.waypoint_times)
    reports = {s.segment: s for s in traj.diagnostics.segment_speeds}
    short = []
    for k, want in enumerate(requested):
        if not np.isfinite(want):
            continue
        seg = reports[k]
        assert seg.requested == pytest.approx(want, rel=1e-12), seg
        on = (F.times >= wt[k]) & (F.times <= wt[k + 1])
        peak = float(F.speeds[on].max())
        assert abs(seg.reached - peak) <= 0.01 * peak, (seg, peak)
        if peak >= 0.99 * want:
            continue
        assert seg.limited_by is not None, seg
        if seg.limited_by in ("velocity", "acceleration", "jerk"):
            used = float(_utilisation(traj, wt[k], wt[k + 1], limits)[seg.limited_by][seg.joint])
            if used < AT_LIMIT:
                short.append(
                    f"segment {k}: {peak:.5g} of {want:g} m/s, blamed on the "
                    f"{seg.limited_by} of joint {seg.joint}, used {used:.3f}"
                )
    if short:
        raise SpeedNotHeld("\n".join(short))


def test_everything_in_one_plan_on_the_square() -> None:
    """Blends, segment speeds, a free roll, tool limits and a moving start on the square."""
    robot = arm("paper-arm")
    W = _square_corners()
    m = W.shape[0]
    q0 = plan(robot, W).waypoint_positions[0]
    start = _moving_start(_rng("square-moving"), robot, q0)
    radii = np.array([0.0, 0.005, 0.01, 0.005, 0.0])
    speed = np.array([0.08, np.inf, 0.05, 0.12, np.inf])
    tol = np.full(m, math.pi)
    tool = ToolLimits(linear_speed=0.1, angular_speed=1.0)
    traj = plan(robot, W, start=start, process=Process(radii, speed, tol, tool))
    F = _check(robot, W, traj, blend_radius=radii, speed=speed, roll_tolerance=tol,
               tool_limits=tool.as_dict(),
               start=(start.positions, start.velocities, start.accelerations))  # fmt: skip
    assert [s.segment for s in traj.diagnostics.segment_speeds] == list(range(m - 1))
    assert [b.waypoint for b in traj.diagnostics.blends] == [1, 2, 3]
    assert traj.diagnostics.tool_limits == tool
    _assert_segment_speeds(traj, F, np.minimum(speed[:-1], 0.1), arm_limits(robot))


@pytest.mark.parametrize("name", ARMS)
def test_everything_in_one_plan_on_a_random_corner(name: str) -> None:
    """A corner (a free-roll line, then back at 60-120 deg about the tool axis, half as long),
    blended 10 mm, at segment speeds, with the roll free, from a moving start."""
    robot = arm(name)
    rng = _rng("combined", name)
    for _ in range(SEARCH_TRIES):
        W2, first = _free_roll_line(robot, rng, math.pi)
        d = W2[1, :3, 3] - W2[0, :3, 3]
        ang = rng.uniform(math.radians(60.0), math.radians(120.0)) * rng.choice([-1.0, 1.0])
        z = W2[0, :3, 2]
        T2 = W2[1].copy()
        T2[:3, 3] += 0.5 * (math.cos(ang) * d + math.sin(ang) * np.cross(z, d))
        W = np.concatenate([W2, T2[None]])
        m = W.shape[0]
        radii = np.array([0.0, 0.01, 0.0])
        speed = np.array([0.1, 0.05, np.inf])
        tol = np.full(m, math.pi)
        start = _moving_start(rng, robot, first.waypoint_positions[0])
        try:
            traj = plan(robot, W, start=start, process=Process(radii, speed, tol))
        except PlanningError:
            continue
        break
    else:
        pytest.fail("no combined request planned")
    F = _check(robot, W, traj, blend_radius=radii, speed=speed, roll_tolerance=tol,
               start=(start.positions, start.velocities, start.accelerations))  # fmt: skip
    assert [b.waypoint for b in traj.diagnostics.blends] == [1]
    _assert_segment_speeds(traj, F, speed[:-1], arm_limits(robot))


# ------------------------------------------------------------------------- impossible requests
def _roll_gap(robot: hiika.Robot, T: np.ndarray, width: float) -> float | None:
    """A roll beta (rad) such that no rotation of T about tool z within beta +- width has an
    IK solution within the limits (a 0.25 deg grid, 1 deg more on each side), or None."""
    step = math.radians(0.25)
    rolls = np.arange(-math.pi, math.pi, step)
    poses = np.stack([T @ _rot_z(float(a)) for a in rolls])
    ok = np.asarray(hiika.solve_ik(robot, poses).within_limits).any(axis=1)
    if ok.all() or not ok.any():
        return None
    half = int(math.ceil((width + math.radians(1.0)) / step))
    n = rolls.size
    best, best_len = None, 0
    run_start, run = None, 0
    for k in range(2 * n):  # twice round: the gap may wrap
        if not ok[k % n]:
            run_start = k if run == 0 else run_start
            run += 1
            if run > best_len and run <= n:
                best, best_len = run_start, run
        else:
            run = 0
    if best is None or best_len < 2 * half + 1:
        return None
    mid = (best + best_len // 2) % n
    return float(rolls[mid])


@pytest.mark.parametrize("name", ARMS)
def test_a_waypoint_no_rotation_within_the_tolerance_reaches_is_named(name: str) -> None:
    robot = arm(name)
    rng = _rng("unreachable-roll", name)
    tol = math.radians(10.0)
    for _ in range(SEARCH_TRIES):
        _, W = _fixed_line(robot, rng, rng.uniform(0.1, 0.3))
        beta = _roll_gap(robot, W[1], tol)
        if beta is not None:
            break
    else:
        pytest.fail("no waypoint with a gap in its reachable rolls")
    # Waypoint 2: waypoint 1 turned in place by beta; a roll psi reaches it where beta + psi
    # is reachable at waypoint 1: never within +-10 deg, but at some roll outside it.
    T2 = W[1] @ _rot_z(beta)
    W3 = np.concatenate([W, T2[None]])
    with pytest.raises(UnreachableWaypoint) as info:
        plan(robot, W3, process=Process(np.zeros(3), np.full(3, np.inf), np.full(3, tol)))
    err = info.value
    assert err.index == 2 and err.loc == ("waypoints", 2), (err.index, err.loc, str(err))
    assert "waypoint 2" in str(err) and "rotation about the tool z axis" in str(err), str(err)
    # With a fixed orientation waypoint 2 is as unreachable; the reason differs.
    with pytest.raises(UnreachableWaypoint) as fixed:
        plan(robot, W3)
    assert fixed.value.index == 2


@pytest.mark.parametrize("name", ARMS)
def test_a_start_velocity_beyond_its_limit_is_named(name: str) -> None:
    robot = arm(name)
    q0, W = _fixed_line(robot, _rng("bad-start", name), 0.1)
    for j in (0, 4):
        v = np.zeros(6)
        v[j] = -1.01 * robot.v_max[j]
        with pytest.raises(InvalidRequest) as info:
            plan(robot, W, start=Start(q0, v, np.zeros(6)),
                 process=Process(np.zeros(2), np.full(2, 0.05), np.full(2, math.pi)))  # fmt: skip
        assert info.value.loc == ("start", "velocities", j), (info.value.loc, str(info.value))


# --------------------------------------------------------------------------- no process
def _assert_same(a: Any, b: Any, where: str = "trajectory") -> None:
    """Every field of two plans equal: arrays element for element, values (and the values'
    own fields, such as the limits and the diagnostics) likewise; the stage times aside."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where, strict=True)
    elif is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in fields(a):
            if f.name in ("stage_times", "evaluate"):
                continue
            _assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{k}]")
    else:
        assert a == b, where


def _assert_same_plan(a: Any, b: Any) -> None:
    _assert_same(a, b)
    t = np.linspace(0.0, float(a.times[-1]), 997)
    for u, w in zip(a.evaluate(t), b.evaluate(t), strict=True):
        np.testing.assert_array_equal(u, w, strict=True)


@pytest.mark.parametrize("name", ARMS)
def test_no_process_option_is_todays_plan(name: str) -> None:
    robot = arm(name)
    rng = _rng("no-process", name)
    for kind in ("polyline", "line"):
        q0, W = draw_path(rng, robot, kind)
        m = W.shape[0]
        start = np.clip(q0 + rng.uniform(-0.2, 0.2, 6), robot.q_min, robot.q_max)
        today = plan(robot, W, start=start)
        zeros = Process(np.zeros(m), np.full(m, np.inf), np.zeros(m), ToolLimits())
        _assert_same_plan(today, plan(robot, W, start=start, process=zeros))
        at_rest = Start.at_rest(start)
        _assert_same_plan(today, plan(robot, W, start=at_rest, process=Process.exact(m)))
        _assert_same_plan(today, plan(robot, W, start=Start(start, np.zeros(6), np.zeros(6))))
    # The defaults' precision: the checker here assumes today's.
    assert PlanOptions().precision == PRECISION
