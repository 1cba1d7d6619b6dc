"""plan() on seeded random Cartesian paths keeps every planning promise (independent checker).

Paths are lines, arcs and polylines (one with a rotation in place) with random tool orientations,
made reachable by construction: their waypoints are the FK of random in-limit joint
configurations away from singularities (smallest singular value of the numeric Jacobian) and of
small joint-space excursions from them. Every arm of ``tests/arms.py``, with and without a start
off the path (an approach move), with scaled and with per-request limits, other sample periods
and a tighter precision. Each plan is judged by ``tests/trajectory_checks.py`` (differences of
positions, FK against the request's path, the promised values as literals), never by the
planner's own diagnostics; those are only checked to agree with the independent values.

A drawn path that the planner legitimately refuses (a PlanningError that names the waypoint and
says why) is replaced by the next draw of the same case; the refusals are counted and most
draws must plan.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace
from functools import cache
from typing import Any

import numpy as np
import pytest

import hiika
from planner import Limits, PlanningError, PlanOptions, plan
from tests.arms import ALL_ARMS, arm
from tests.trajectory_checks import (
    KINDS,
    ArmLimits,
    arm_limits,
    assert_diagnostics_consistent,
    check_trajectory,
    draw_path,
)

PERIODS = (0.004, 0.002, 0.008)
ATTEMPTS = 3  # draws per case before the case counts as unplannable


@dataclass(frozen=True)
class Case:
    arm: str
    kind: str
    start: bool  # a start off the path: an approach move first
    scaled: bool  # velocity/acceleration/jerk scale factors < 1
    override: bool  # per-request velocity limits replacing the robot's
    tight: bool  # precision 0.5 mm / 0.005 rad instead of the defaults
    period: float

    @property
    def id(self) -> str:
        on = {
            "start": self.start,
            "scaled": self.scaled,
            "override": self.override,
            "tight": self.tight,
        }
        flags = [name for name, flag in on.items() if flag]
        return "-".join([self.arm, self.kind, *flags, f"{self.period * 1e3:g}ms"])


CASES = [
    Case(
        name,
        kind,
        start=(ai + ki) % 2 == 0,
        scaled=(ai + ki // 2) % 2 == 1,
        override=(4 * ai + ki) % 5 == 2,
        tight=(4 * ai + ki) % 4 == 3,
        period=PERIODS[(4 * ai + ki) % 3],
    )  # fmt: skip
    for ai, name in enumerate(ALL_ARMS)
    for ki, kind in enumerate(KINDS)
]


@dataclass
class Planned:
    case: Case
    robot: hiika.Robot
    waypoints: np.ndarray
    start: np.ndarray | None
    options: PlanOptions
    limits: ArmLimits
    traj: Any


Request = tuple[
    hiika.Robot, np.ndarray, "np.ndarray | None", PlanOptions, "Limits | None", ArmLimits
]


def _request(case: Case, attempt: int) -> Request:
    """Draw number ``attempt`` of a case: robot, waypoints, start, options, limits override,
    and the limits the plan must obey (computed here, from the robot and the request)."""
    robot = arm(case.arm)
    rng = np.random.default_rng([zlib.crc32(case.id.encode()), attempt])
    q0, W = draw_path(rng, robot, case.kind)
    start = None
    if case.start:
        start = np.clip(q0 + rng.uniform(-0.4, 0.4, 6), robot.q_min, robot.q_max)
    o = PlanOptions(sample_period=case.period)
    if case.tight:
        o = replace(o, precision=5e-4, precision_rotation=5e-3)
    vs = as_ = js = 1.0
    if case.scaled:
        vs, as_, js = (float(x) for x in rng.uniform(0.3, 0.9, 3))
        o = replace(o, velocity_scale=vs, acceleration_scale=as_, jerk_scale=js)
    override, velocity = None, None
    if case.override:
        velocity = robot.v_max * rng.uniform(0.4, 1.0, 6)
        override = Limits(robot.q_min, robot.q_max, velocity, robot.a_max, robot.j_max)
    lim = arm_limits(robot, velocity=velocity, velocity_scale=vs, acceleration_scale=as_,
                     jerk_scale=js)  # fmt: skip
    return robot, W, start, o, override, lim


@cache
def planned(case: Case) -> tuple[Planned | None, tuple[tuple[int, PlanningError], ...]]:
    """The case's first plannable draw (None if none of ATTEMPTS plans), and the refusals."""
    refusals: list[tuple[int, PlanningError]] = []
    for attempt in range(ATTEMPTS):
        robot, W, start, o, override, lim = _request(case, attempt)
        try:
            traj = plan(robot, W, start=start, options=o, limits=override)
        except PlanningError as err:
            refusals.append((attempt, err))
            continue
        return Planned(case, robot, W, start, o, lim, traj), tuple(refusals)
    return None, tuple(refusals)


class PathPrecisionExceeded(AssertionError):
    """The known planner bug below: the only broken promise is the path precision."""


#: Draws on which the planner returns a trajectory off the path by more than the precision,
#: case id -> what the checker measured. Strict: when it is fixed the mark must go. (The last
#: one, "long-wide-polyline-spin-scaled-tight-8ms", 0.5204 mm against 0.5 mm: the path timed
#: again through every sample was returned unchecked; plan() now checks it and bisects.)
KNOWN_PRECISION_BUG: dict[str, str] = {}


def _param(case: Case) -> Any:
    if case.id not in KNOWN_PRECISION_BUG:
        return pytest.param(case, id=case.id)
    reason = (f"planner bug: the path timed again through every sample is not checked against "
              f"the precision ({KNOWN_PRECISION_BUG[case.id]})")  # fmt: skip
    mark = pytest.mark.xfail(strict=True, raises=PathPrecisionExceeded, reason=reason)
    return pytest.param(case, id=case.id, marks=mark)


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_random_path_keeps_every_promise(case: Case) -> None:
    p, _ = planned(case)
    assert p is not None, f"none of {ATTEMPTS} draws of {case.id} planned"
    F = check_trajectory(p.robot, p.waypoints, p.traj, p.limits, sample_period=case.period,
                         start=p.start, precision=p.options.precision,
                         precision_rotation=p.options.precision_rotation)  # fmt: skip
    if case.id in KNOWN_PRECISION_BUG:
        off_path = [f for f in F.failures if "off the path" in f]
        F.failures = [f for f in F.failures if "off the path" not in f]
        F.raise_failures()  # any other broken promise is a real failure
        if off_path:
            raise PathPrecisionExceeded("\n".join(off_path))
    F.raise_failures()
    assert_diagnostics_consistent(p.traj, F, p.limits)
    if case.start:
        assert p.traj.waypoint_times[0] > 0  # the approach move takes time
    else:
        assert p.traj.waypoint_times[0] == 0.0


def test_most_random_paths_plan_and_refusals_say_why() -> None:
    attempts, refused = 0, []
    for case in CASES:
        p, refusals = planned(case)
        attempts += len(refusals) + (p is not None)
        refused += [(case.id, a, err) for a, err in refusals]
    assert len(refused) <= 0.25 * attempts, [f"{c}#{a}: {e}" for c, a, e in refused]
    for cid, a, err in refused:
        # A refusal names the request's waypoint and says why (README "Planning").
        assert err.index is not None and err.loc == ("waypoints", err.index), (cid, a, err)
        assert f"waypoint {err.index}" in str(err) and err.reason != "planning_failed", err


def test_the_cases_cover_every_arm_and_option() -> None:
    """The case table crosses arms, path kinds, approach moves, scaled/overridden limits."""
    assert {c.arm for c in CASES} == set(ALL_ARMS) and {c.kind for c in CASES} == set(KINDS)
    for flag in ("start", "scaled", "override", "tight"):
        assert 0 < sum(getattr(c, flag) for c in CASES) < len(CASES), flag
    assert any(c.start and c.scaled for c in CASES)
    assert {c.period for c in CASES} == set(PERIODS)
