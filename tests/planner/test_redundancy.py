"""The rotation about the tool axis as a redundancy resolved by the ladder DP.

Every check is independent of the resolution's own numbers: the selected joints are put
through forward kinematics and compared with the nominal path (tool point, tool z axis) and
with the nominal pose turned by the reported roll; the roll's continuity and tolerance, the
joint limits and steps are measured on the output. The search cases are found by a seeded
search here, never copied from the code's output.
"""

from __future__ import annotations

import math
from itertools import product

import numpy as np
import pytest

from hiika import Robot, forward_kinematics, pose_errors, solve_ik
from planner.ik_along_path import select_branches, solve_along_path
from planner.ladder import Ladder, compact
from planner.path import SampledPath, sample_path
from planner.redundancy import (
    RollGrid,
    ToolRoll,
    _whittaker,
    resolve_roll,
    sample_tolerance,
)
from planner.selection import ValueJump, ValueStep, select_dp
from planner.step_costs import path_cost
from planner.types import Limits, PlanningError, PlanOptions, UnreachableWaypoint

OPTIONS = PlanOptions()
GRID = RollGrid()


def _limits(robot: Robot) -> Limits:
    return Limits(robot.q_min, robot.q_max, robot.v_max, robot.a_max, robot.j_max)


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def _rot_z(a: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return T


def _line(T0: np.ndarray, direction: np.ndarray, length: float) -> SampledPath:
    T1 = T0.copy()
    T1[:3, 3] += length * direction
    return sample_path(np.stack([T0, T1]), max_step_translation=0.005, max_step_rotation=0.05)


def _across_axis(rng: np.random.Generator, z: np.ndarray) -> np.ndarray:
    d = rng.normal(size=3)
    d -= d.dot(z) * z
    return d / np.linalg.norm(d)


def _fixed_fails_somewhere(robot: Robot, path: SampledPath) -> bool:
    """Some sample has no solution within the limits with the roll fixed (hiika directly)."""
    return not bool(np.all(np.asarray(solve_ik(robot, path.poses).within_limits).any(axis=1)))


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(a + np.pi, 2 * np.pi) - np.pi


def _check(robot: Robot, nominal: SampledPath, rolled: SampledPath, q: np.ndarray,
           tol: np.ndarray, limits: Limits) -> None:  # fmt: skip
    """The resolution's output against FK, the tolerance, the grid step and the limits."""
    roll = rolled.roll
    assert roll.shape == (len(nominal),) and np.all(np.isfinite(roll))
    np.testing.assert_array_equal(rolled.poses, nominal.poses)
    T = forward_kinematics(robot, q)
    # Exact at the turned targets, built here from the nominal poses and the reported roll.
    targets = np.stack([P @ _rot_z(float(a)) for P, a in zip(nominal.poses, roll, strict=True)])
    dp, dr = pose_errors(T, targets)
    assert dp.max() < 1e-9 and dr.max() < 1e-9
    # The tool point and the tool z axis are the nominal path's; the rest is a turn about z.
    assert np.abs(T[:, :3, 3] - nominal.poses[:, :3, 3]).max() < 1e-9
    assert np.abs(T[:, :3, 2] - nominal.poses[:, :3, 2]).max() < 1e-9
    rel = np.swapaxes(nominal.poses[:, :3, :3], 1, 2) @ T[:, :3, :3]
    turn = np.arctan2(rel[:, 1, 0], rel[:, 0, 0])
    assert np.abs(_wrap(turn - roll)).max() < 1e-9
    assert np.all(np.abs(_wrap(roll)) <= tol + 1e-12)
    # Continuous: no step of the roll beyond what the grid allows.
    assert np.abs(np.diff(roll)).max(initial=0.0) <= GRID.window * GRID.resolution + 1e-12
    assert np.all(q >= limits.q_min - 1e-9) and np.all(q <= limits.q_max + 1e-9)
    assert np.abs(np.diff(q, axis=0)).max() <= OPTIONS.jump_threshold


def _find_line(robot: Robot, rng: np.random.Generator, accept, tries: int = 400):
    """A seeded search for a straight line (10-30 cm, across the tool axis) that ``accept``
    takes; returns what it returns."""
    for _ in range(tries):
        q = rng.uniform(robot.q_min, robot.q_max)
        T0 = forward_kinematics(robot, q)
        out = accept(T0)
        if out is not None:
            return out
    pytest.fail("the seeded search found no line")


def test_free_roll_plans_a_line_the_fixed_orientation_cannot(robot, rng):
    limits = _limits(robot)

    def accept(T0):
        T0 = T0.copy()
        T0[:3, :3] = _random_rotation(rng)  # a random tool direction at a reachable point
        path = _line(T0, _across_axis(rng, T0[:3, 2]), rng.uniform(0.1, 0.3))
        if not _fixed_fails_somewhere(robot, path):
            return None
        tol = np.full(len(path), np.pi)
        try:
            return path, tol, resolve_roll(robot, path, tol, limits, None, OPTIONS)
        except PlanningError:
            return None

    path, tol, (rolled, ik, sel) = _find_line(robot, rng, accept)
    _check(robot, path, rolled, sel.q, tol, limits)
    # The IK returned is that of the rolled targets, and the selection is its own.
    np.testing.assert_array_equal(ik.q[np.arange(len(path)), sel.slot], sel.q)


def test_tolerance_of_20_deg_keeps_the_roll_within_it(robot, rng):
    limits = _limits(robot)
    tol20 = math.radians(20.0)

    def accept(T0):
        # The nominal orientation is a reachable one turned back by 10-20 deg about tool z, so
        # that the start needs some roll.
        T0 = T0 @ _rot_z(-rng.uniform(math.radians(10.0), tol20) * rng.choice([-1, 1]))
        path = _line(T0, _across_axis(rng, T0[:3, 2]), rng.uniform(0.1, 0.3))
        if not _fixed_fails_somewhere(robot, path):
            return None
        tol = np.full(len(path), tol20)
        try:
            return path, tol, resolve_roll(robot, path, tol, limits, None, OPTIONS)
        except PlanningError:
            return None

    path, tol, (rolled, _, sel) = _find_line(robot, rng, accept)
    _check(robot, path, rolled, sel.q, tol, limits)
    assert np.abs(rolled.roll).max() <= tol20 + 1e-12
    assert np.abs(rolled.roll).max() > 0.0  # the fixed orientation fails: some roll is used


def test_unreachable_waypoint_is_named(robot, rng):
    limits = _limits(robot)

    def accept(T0):
        T0 = T0.copy()
        T0[:3, :3] = _random_rotation(rng)
        d = _across_axis(rng, T0[:3, 2])
        path = _line(T0, d, 0.1)
        try:
            resolve_roll(robot, path, np.full(len(path), math.radians(30.0)), limits, None,
                         OPTIONS)  # fmt: skip
        except PlanningError:
            return None
        return T0, d

    T0, d = _find_line(robot, rng, accept)
    T1, T2, T3 = T0.copy(), T0.copy(), T0.copy()
    T1[:3, 3] += 0.1 * d
    T2[:3, 3] += 0.05 * d
    T3[:3, 3] = T2[:3, 3] + 1.5 * d  # 1.5 m further out: beyond the arm's reach (0.7 m)
    path = sample_path(np.stack([T0, T1, T2, T3]), max_step_translation=0.005,
                       max_step_rotation=0.05)  # fmt: skip
    tol = sample_tolerance(path, np.full(4, math.radians(30.0)))
    with pytest.raises(UnreachableWaypoint) as info:
        resolve_roll(robot, path, tol, limits, None, OPTIONS)
    assert info.value.index == 3
    assert "no rotation about the tool z axis within +-30 deg reaches" in str(info.value)
    assert "between waypoints 2 and 3" in str(info.value)


def test_zero_tolerance_is_todays_selection(robot, rng):
    limits = _limits(robot)
    start = np.deg2rad([90, 90, 90, 0, -90, -90])
    q = rng.uniform(robot.q_min, robot.q_max, (3, 6))
    path = sample_path(forward_kinematics(robot, q), max_step_translation=0.005,
                       max_step_rotation=0.05)  # fmt: skip
    for st in (None, start):
        ik = solve_along_path(robot, path.poses, OPTIONS.ik_method)
        try:
            today = select_branches(ik, limits, st, OPTIONS, path)
        except PlanningError as err:
            with pytest.raises(type(err)) as info:
                resolve_roll(robot, path, np.zeros(len(path)), limits, st, OPTIONS)
            assert str(info.value) == str(err)
            continue
        rolled, ik2, sel = resolve_roll(robot, path, np.zeros(len(path)), limits, st, OPTIONS)
        assert rolled is path
        np.testing.assert_array_equal(ik2.q, ik.q)
        np.testing.assert_array_equal(sel.q, today.q)
        np.testing.assert_array_equal(sel.choice, today.choice)
        assert sel.cost == today.cost


def test_grid_holds_zero_the_tolerance_ends_and_the_resolution(robot):
    T = np.eye(4)
    T[:3, 3] = [0.3, 0.0, 0.2]
    path = SampledPath(np.stack([T] * 5), np.array([0, 4]))
    tol = np.array([0.0, math.radians(5.0), math.radians(20.0), math.radians(95.0), math.pi])
    G = ToolRoll(robot, path, tol, "hiika", GRID).grid()
    for i in range(5):
        g = G[i][np.isfinite(G[i])]
        assert np.any(g == 0.0)
        assert np.all(np.abs(g) <= tol[i] + 1e-15)
        if 0.0 < tol[i] < math.pi:
            assert g.min() == -tol[i] and g.max() == tol[i]
        step = np.diff(np.sort(g))
        assert np.all(step <= GRID.resolution + 1e-12)
    circle = np.sort(G[4][np.isfinite(G[4])])
    assert circle.size == 36
    # Around the circle, the wrap-around gap is a grid step too.
    assert 2 * math.pi - (circle[-1] - circle[0]) <= GRID.resolution + 1e-12


def test_sample_tolerance_takes_the_smaller_between_waypoints():
    T = np.eye(4)
    poses = np.stack([T] * 7)
    path = SampledPath(poses, np.array([0, 3, 6]))
    tol = sample_tolerance(path, np.array([0.5, 0.1, 0.3]))
    np.testing.assert_array_equal(tol, [0.5, 0.1, 0.1, 0.1, 0.1, 0.1, 0.3])


def test_whittaker_solves_its_normal_equations(rng):
    for n in (3, 4, 5, 40):
        u = rng.normal(size=n)
        D = np.diff(np.eye(n), 2, axis=0)
        x = np.linalg.solve(np.eye(n) + 7.0 * D.T @ D, u)
        np.testing.assert_allclose(_whittaker(u, 7.0), x, rtol=0, atol=1e-12)


def _value_ladder(rng: np.random.Generator, n: int, C: int) -> Ladder:
    q = rng.uniform(-0.3, 0.3, (n, C, 6)).cumsum(axis=0)
    valid = rng.random((n, C)) < 0.8
    valid[:, 0] = True
    value = np.round(rng.uniform(-np.pi, np.pi, (n, C)), 1)
    return Ladder(q=np.where(valid[..., None], q, np.nan), valid=valid,
                  slot=np.where(valid, np.arange(C)[None], -1), singular=np.zeros((n, C), int),
                  n_exist=valid.sum(1), n_within=valid.sum(1), reasons=("",) * n,
                  value=np.where(valid, value, np.nan),
                  value_index=np.where(valid, np.arange(C)[None], -1))  # fmt: skip


def test_value_step_dp_is_optimal_against_brute_force(rng):
    v_max = np.array([2.0, 2.0, 2.5, 3.0, 3.0, 3.5])
    step = ValueStep(2.0, 2 * np.pi)
    for _ in range(40):
        lad = _value_ladder(rng, 4, 4)
        best = math.inf
        for seq in product(range(4), repeat=4):
            c = np.array(seq)
            if not lad.valid[np.arange(4), c].all():
                continue
            q, v = lad.q[np.arange(4), c], lad.value[np.arange(4), c]
            d = np.abs(v[1:] - v[:-1]) % (2 * np.pi)
            if np.any(np.minimum(d, 2 * np.pi - d) > 2.0) or np.abs(np.diff(q, axis=0)).max() > 0.5:
                continue
            best = min(best, path_cost(q, v_max))
        try:
            sel = select_dp(compact(lad), v_max, value_step=step)
        except PlanningError:
            assert best == math.inf
            continue
        assert sel.cost == pytest.approx(best, rel=1e-12)


def test_value_jump_is_named():
    # Two rungs whose joints are equal and whose values lie half a turn apart.
    q = np.zeros((2, 1, 6))
    lad = Ladder(q=q, valid=np.ones((2, 1), bool), slot=np.zeros((2, 1), int),
                 singular=np.zeros((2, 1), int), n_exist=np.ones(2, int),
                 n_within=np.ones(2, int), reasons=("", ""), value=np.array([[0.0], [np.pi]]),
                 value_index=np.zeros((2, 1), int))  # fmt: skip
    with pytest.raises(ValueJump) as info:
        select_dp(lad, np.ones(6), value_step=ValueStep(0.2, 2 * np.pi))
    assert info.value.sample == 1 and info.value.change == pytest.approx(np.pi)
    # Without the constraint the same ladder is fine.
    select_dp(lad, np.ones(6))


def test_compact_keeps_every_valid_candidate_in_order(rng):
    lad = _value_ladder(rng, 6, 9)
    small = compact(lad)
    assert small.q.shape[1] == lad.valid.sum(axis=1).max()
    for i in range(6):
        np.testing.assert_array_equal(small.q[i][small.valid[i]], lad.q[i][lad.valid[i]])
        np.testing.assert_array_equal(small.value[i][small.valid[i]], lad.value[i][lad.valid[i]])
