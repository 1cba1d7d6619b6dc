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
from scipy.spatial.transform import Rotation, Slerp

import hiika
from planner import Limits, PlanningError, PlanOptions, plan
from tests.arms import ALL_ARMS, arm
from tests.trajectory_checks import (
    ArmLimits,
    arm_limits,
    assert_diagnostics_consistent,
    check_trajectory,
)

KINDS = ("line", "arc", "polyline", "polyline-spin")
PERIODS = (0.004, 0.002, 0.008)
ATTEMPTS = 3  # draws per case before the case counts as unplannable
MARGIN = 0.3  # rad from the joint limits for the first configuration
SIGMA_MIN = 0.08  # smallest singular value of the Jacobian (m and rad per rad) of every vertex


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
        on = {"start": self.start, "scaled": self.scaled, "override": self.override,
              "tight": self.tight}
        flags = [name for name, flag in on.items() if flag]
        return "-".join([self.arm, self.kind, *flags, f"{self.period * 1e3:g}ms"])


CASES = [
    Case(name, kind, start=(ai + ki) % 2 == 0, scaled=(ai + ki // 2) % 2 == 1,
         override=(4 * ai + ki) % 5 == 2, tight=(4 * ai + ki) % 4 == 3,
         period=PERIODS[(4 * ai + ki) % 3])  # fmt: skip
    for ai, name in enumerate(ALL_ARMS)
    for ki, kind in enumerate(KINDS)
]


def _fk(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    return hiika.forward_kinematics(robot, np.asarray(q, dtype=np.float64))


def sigma_min(robot: hiika.Robot, q: np.ndarray, eps: float = 1e-6) -> float:
    """Smallest singular value of the numeric Jacobian (position; rotation vector) at q."""
    J = np.empty((6, 6))
    for j in range(6):
        d = np.zeros(6)
        d[j] = eps
        A, B = _fk(robot, q - d), _fk(robot, q + d)
        J[:3, j] = (B[:3, 3] - A[:3, 3]) / (2 * eps)
        J[3:, j] = Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).as_rotvec() / (2 * eps)
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def _regular(robot: hiika.Robot, q: np.ndarray, margin: float) -> bool:
    inside = np.all((q > robot.q_min + margin) & (q < robot.q_max - margin))
    return bool(inside) and sigma_min(robot, q) > SIGMA_MIN


def _config(rng: np.random.Generator, robot: hiika.Robot) -> np.ndarray:
    for _ in range(500):
        q = rng.uniform(robot.q_min + MARGIN, robot.q_max - MARGIN)
        if _regular(robot, q, MARGIN):
            return q
    raise AssertionError("no regular configuration drawn")


def _excursion(rng: np.random.Generator, robot: hiika.Robot, q: np.ndarray,
               size: float) -> np.ndarray:  # fmt: skip
    for _ in range(500):
        q2 = q + rng.uniform(-size, size, 6)
        if _regular(robot, q2, 0.05):
            return q2
    raise AssertionError("no regular excursion drawn")


def _arc(rng: np.random.Generator, T0: np.ndarray, T1: np.ndarray, T2: np.ndarray) -> np.ndarray:
    """Waypoints on the circle through the positions of T0, T1, T2 from T0 to T2 (through T1's
    side), orientations slerped from T0's to T2's."""
    p0, p1, p2 = T0[:3, 3], T1[:3, 3], T2[:3, 3]
    a, b = p1 - p0, p2 - p0
    n = np.cross(a, b)
    centre = p0 + np.linalg.solve(np.array([a, b, n]), [a @ a / 2, b @ b / 2, 0.0])
    e1 = p0 - centre
    r = np.linalg.norm(e1)
    e1 /= r
    e2 = np.cross(n / np.linalg.norm(n), e1)
    if (p1 - centre) @ e2 < 0:  # go round through T1's side
        e2 = -e2
    v2 = p2 - centre
    sweep = np.arctan2(v2 @ e2, v2 @ e1) % (2 * np.pi)
    m = int(rng.integers(6, 12))
    u = np.linspace(0.0, 1.0, m)
    W = np.repeat(T0[None], m, axis=0)
    W[:, :3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix([T0[:3, :3], T2[:3, :3]]))(u).as_matrix()
    W[:, :3, 3] = centre + r * (np.cos(u * sweep)[:, None] * e1 + np.sin(u * sweep)[:, None] * e2)
    W[0], W[-1] = T0, T2
    return W


def draw_path(rng: np.random.Generator, robot: hiika.Robot, kind: str
              ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A reachable path of the kind: (its first configuration q0, waypoints (m, 4, 4))."""
    q0 = _config(rng, robot)
    if kind in ("line", "arc"):
        q2 = _excursion(rng, robot, q0, 0.25)
        T0, T2 = _fk(robot, q0), _fk(robot, q2)
        if kind == "line":
            return q0, np.stack([T0, T2])
        return q0, _arc(rng, T0, _fk(robot, 0.5 * (q0 + q2)), T2)
    qs = [q0]
    for _ in range(int(rng.integers(2, 5))):
        qs.append(_excursion(rng, robot, qs[-1], 0.2))
    W = _fk(robot, np.stack(qs))
    if kind == "polyline-spin":  # a rotation in place at one vertex
        k = int(rng.integers(0, len(qs)))
        S = W[k].copy()
        S[:3, :3] = S[:3, :3] @ Rotation.from_rotvec(rng.uniform(-0.3, 0.3, 3)).as_matrix()
        W = np.concatenate([W[: k + 1], S[None], W[k + 1 :]])
    return q0, W


@dataclass
class Planned:
    case: Case
    robot: hiika.Robot
    waypoints: np.ndarray
    start: np.ndarray | None
    options: PlanOptions
    limits: ArmLimits
    traj: Any


Request = tuple[hiika.Robot, np.ndarray, "np.ndarray | None", PlanOptions, "Limits | None",
                ArmLimits]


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


#: Draws on which the planner returns a trajectory off the path by more than the precision: the
#: spline through the sampled waypoints strays, plan() times the path again through every
#: sample (README "Planning" 5.) and returns that without checking it. The planner's own
#: diagnostics report the excess (0.520 mm against 0.5 mm here). Strict: when it is fixed the
#: mark must go.
KNOWN_PRECISION_BUG = {
    "long-wide-polyline-spin-scaled-tight-8ms": "0.5204 mm from the path, precision 0.5 mm",
}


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
        assert err.field == "waypoints" and err.index is not None, (cid, a, err)
        assert f"waypoint {err.index}" in str(err) and err.reason != "planning_failed", err


def test_the_cases_cover_every_arm_and_option() -> None:
    """The case table crosses arms, path kinds, approach moves, scaled/overridden limits."""
    assert {c.arm for c in CASES} == set(ALL_ARMS) and {c.kind for c in CASES} == set(KINDS)
    for flag in ("start", "scaled", "override", "tight"):
        assert 0 < sum(getattr(c, flag) for c in CASES) < len(CASES), flag
    assert any(c.start and c.scaled for c in CASES)
    assert {c.period for c in CASES} == set(PERIODS)
