"""Tests of planner.timing: limits on dense samples, waypoints, rest, continuity, edge cases."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

from planner.timing import (
    DUPLICATE_TOLERANCE,
    TimedPath,
    approach_move,
    concatenate,
    time_parameterize,
)
from planner.types import DeadlineExceeded, Limits, TimingError

V_MAX = np.array([2.0, 2.0, 2.5, 3.0, 3.0, 3.5])
A_MAX = np.array([5.0, 5.0, 6.0, 8.0, 8.0, 10.0])
J_MAX = np.array([25.0, 25.0, 30.0, 40.0, 40.0, 50.0])
TOL = 1e-6  # |value| / limit <= 1 + TOL
DENSE = 5e-4  # dense check period [s], 2 kHz


def smooth_path(n: int, seed: int, *, amplitude: float = 1.0) -> np.ndarray:
    """Returns a smooth random 6-DOF joint path, shape (n, 6) [rad]: three sine harmonics."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, n)[:, None]
    q = np.zeros((n, 6))
    for k in range(3):
        a = rng.normal(0.0, amplitude / (k + 1), 6)
        f = rng.uniform(0.3, 1.5) * (k + 1)
        phase = rng.uniform(0.0, 2.0 * np.pi, 6)
        q += a * np.sin(2.0 * np.pi * f * u + phase)
    return q


def make_limits(q_min: float | np.ndarray = -10.0, q_max: float | np.ndarray = 10.0) -> Limits:
    """Returns the test limits with the given position limits [rad]."""
    return Limits(
        q_min=np.broadcast_to(np.asarray(q_min, dtype=float), (6,)).copy(),
        q_max=np.broadcast_to(np.asarray(q_max, dtype=float), (6,)).copy(),
        v_max=V_MAX.copy(),
        a_max=A_MAX.copy(),
        j_max=J_MAX.copy(),
    )


@pytest.fixture
def limits() -> Limits:
    """The test limits with generous position limits (+-10 rad)."""
    return make_limits()


def check_trajectory(tp: TimedPath, qs: np.ndarray, limits: Limits, *, sample_period=0.004):
    """Asserts every physical property of a timed path through the waypoints qs (m, 6)."""
    # Times: strictly increasing from 0 at the sample period, the last one at the exact end.
    assert tp.times[0] == 0.0
    assert np.all(np.diff(tp.times) > 0.0)
    assert tp.times[-1] == tp.duration
    np.testing.assert_allclose(np.diff(tp.times)[:-1], sample_period, rtol=0, atol=1e-12)
    assert np.diff(tp.times)[-1] <= sample_period + 1e-12
    # The samples are the exact state.
    for sampled, exact in zip(
        (tp.positions, tp.velocities, tp.accelerations, tp.jerks),
        tp.evaluate(tp.times),
        strict=True,
    ):
        np.testing.assert_allclose(sampled, exact, rtol=0, atol=1e-12)
    # Dense samples, the waypoint times (segment ends) and the output samples.
    t = np.unique(
        np.concatenate(
            [np.arange(0.0, tp.duration, DENSE), [tp.duration], tp.waypoint_times, tp.times]
        )
    )
    q, qd, qdd, qddd = tp.evaluate(t)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qddd))
    assert np.max(np.abs(qd) / limits.v_max) <= 1.0 + TOL
    assert np.max(np.abs(qdd) / limits.a_max) <= 1.0 + TOL
    assert np.max(np.abs(qddd) / limits.j_max) <= 1.0 + TOL
    assert np.all(q >= limits.q_min) and np.all(q <= limits.q_max)
    # Continuity: between neighbouring dense samples nothing jumps beyond what the limits allow.
    dt = np.diff(t)[:, None]
    assert np.all(np.abs(np.diff(q, axis=0)) <= limits.v_max * dt * (1 + TOL) + 1e-12)
    assert np.all(np.abs(np.diff(qd, axis=0)) <= limits.a_max * dt * (1 + TOL) + 1e-12)
    assert np.all(np.abs(np.diff(qdd, axis=0)) <= limits.j_max * dt * (1 + TOL) + 1e-12)
    # Waypoints passed exactly, in order; rest at both ends.
    assert tp.waypoint_times.shape == (qs.shape[0],)
    assert tp.waypoint_times[0] == 0.0 and tp.waypoint_times[-1] == tp.duration
    assert np.all(np.diff(tp.waypoint_times) >= 0.0)
    np.testing.assert_allclose(tp.evaluate(tp.waypoint_times)[0], qs, rtol=0, atol=1e-9)
    for end in (0.0, tp.duration):
        _, v, a, _ = tp.evaluate(np.array([end]))
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
        np.testing.assert_allclose(a, 0.0, atol=1e-12)
    np.testing.assert_allclose(tp.positions[0], qs[0], atol=1e-12)
    np.testing.assert_allclose(tp.positions[-1], qs[-1], atol=1e-12)


def utilisation(tp: TimedPath, limits: Limits) -> float:
    """Returns the peak |value| / limit over velocity, acceleration and jerk, at 1 kHz."""
    _, qd, qdd, qddd = tp.evaluate(np.arange(0.0, tp.duration, 1e-3))
    return max(
        np.max(np.abs(qd) / limits.v_max),
        np.max(np.abs(qdd) / limits.a_max),
        np.max(np.abs(qddd) / limits.j_max),
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_smooth_100_point_path_meets_every_requirement(seed, limits):
    qs = smooth_path(100, seed)
    tp = time_parameterize(qs, limits)
    check_trajectory(tp, qs, limits)
    ratio = tp.duration / tp.time_optimal_duration
    # A jerk limit can only lengthen TOPP-RA's velocity/acceleration optimum.
    assert 1.0 < ratio < 1.5
    # Somewhere a limit is reached: the law is not needlessly slow.
    assert utilisation(tp, limits) > 0.98
    assert set(tp.stage_times) == {"toppra", "jerk", "output"}


def test_dense_1000_point_path(limits):
    qs = smooth_path(1000, 7)
    tp = time_parameterize(qs, limits)
    check_trajectory(tp, qs, limits)
    assert 1.0 < tp.duration / tp.time_optimal_duration < 1.5


def test_sharp_corner(limits):
    # Two straight joint-space segments meeting at a right angle in joints 0 and 1.
    leg = np.linspace(0.0, 1.0, 30)[:, None]
    first = np.hstack([leg, np.zeros((30, 5))])
    second = np.hstack([np.ones((30, 1)), leg, np.zeros((30, 4))])
    qs = np.vstack([first, second[1:]])
    tp = time_parameterize(qs, limits)
    check_trajectory(tp, qs, limits)


def test_tiny_path(limits):
    qs = np.zeros((2, 6))
    qs[1] = [1e-4, -0.5e-4, 0.0, 0.0, 0.0, 0.0]
    tp = time_parameterize(qs, limits)
    check_trajectory(tp, qs, limits)
    assert tp.duration > 0.0


@pytest.mark.parametrize("qs", [np.full((1, 6), 0.3), np.full((5, 6), -0.2)])
def test_single_or_identical_waypoints_give_zero_length(qs, limits):
    tp = time_parameterize(qs, limits)
    assert tp.duration == 0.0
    assert tp.times.shape == (1,) and tp.positions.shape == (1, 6)
    np.testing.assert_array_equal(tp.positions[0], qs[0])
    np.testing.assert_array_equal(tp.velocities, 0.0)
    np.testing.assert_array_equal(tp.accelerations, 0.0)
    np.testing.assert_array_equal(tp.waypoint_times, np.zeros(qs.shape[0]))


def test_duplicates_keep_their_waypoint_times(limits):
    base = smooth_path(40, 3)
    near = base[10] + 0.4 * DUPLICATE_TOLERANCE * np.sign(np.arange(6) - 2.5)
    qs = np.vstack([base[:11], base[10:11], near[None, :], base[11:], base[-1:]])
    tp = time_parameterize(qs, limits)
    check_trajectory(tp, qs, limits)
    assert tp.waypoint_times[10] == tp.waypoint_times[11] == tp.waypoint_times[12]
    assert tp.waypoint_times[-1] == tp.waypoint_times[-2] == tp.duration
    # Removing them changes nothing: the same path, the same duration.
    reference = time_parameterize(base, limits)
    assert tp.duration == pytest.approx(reference.duration, rel=1e-12)


def test_position_limit_close_to_the_path_is_respected():
    qs = smooth_path(12, 4, amplitude=1.5)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(qs, axis=0), axis=1))])
    dense = make_interp_spline(s, qs, k=5)(np.linspace(0.0, s[-1], 20000))
    # Put each joint's upper limit at its highest waypoint: a plain interpolating spline
    # overshoots it (checked here, so that the test can fail).
    q_max = qs.max(axis=0)
    assert np.any(dense > q_max + 1e-4)
    limits = make_limits(q_min=qs.min(axis=0) - 0.5, q_max=q_max)
    tp = time_parameterize(qs, limits)
    check_trajectory(tp, qs, limits)


def test_waypoint_outside_the_position_limits_is_named():
    qs = smooth_path(20, 5)
    limits = make_limits(q_max=np.where(np.arange(6) == 2, qs[7:, 2].max() - 1e-3, 10.0))
    first_outside = int(np.argmax(qs[:, 2] > limits.q_max[2]))
    with pytest.raises(TimingError) as info:
        time_parameterize(qs, limits)
    assert info.value.stage == "path"
    assert info.value.index == first_outside


def test_infeasible_limits_become_a_timing_error():
    qs = smooth_path(20, 6)
    limits = make_limits()
    broken = Limits(
        q_min=limits.q_min,
        q_max=limits.q_max,
        v_max=limits.v_max,
        a_max=np.zeros(6),
        j_max=limits.j_max,
    )
    with pytest.raises(TimingError) as info:
        time_parameterize(qs, broken)
    assert info.value.stage == "toppra"
    assert info.value.detail


def test_deadline_in_the_past(limits):
    # The first check is TOPP-RA's, when its work is done (planner.DEADLINE_STAGES).
    with pytest.raises(DeadlineExceeded) as info:
        time_parameterize(smooth_path(50, 1), limits, deadline=time.monotonic() - 1.0)
    assert info.value.stage == "toppra"


def test_straight_line_agrees_with_ruckig(limits):
    # Two solvers on one straight line: Ruckig's time-optimal jerk-limited move is a lower
    # bound for the path stage, and the path stage (TOPP-RA + box smoothing, which is exactly
    # the jerk-limited S-curve for one limiting joint) should come close to it.
    q0 = np.zeros(6)
    q1 = np.array([1.5, -0.8, 0.6, 0.3, -0.2, 0.9])
    qs = np.linspace(q0, q1, 11)
    path_move = time_parameterize(qs, limits)
    joint_move = approach_move(q0, q1, limits)
    check_trajectory(path_move, qs, limits)
    assert path_move.duration >= joint_move.duration * (1.0 - 1e-9)
    assert path_move.duration <= joint_move.duration * 1.02
    # TOPP-RA's reference and the analytic trapezoid of the same line.
    assert path_move.time_optimal_duration == pytest.approx(
        joint_move.time_optimal_duration, rel=1e-3
    )


def test_approach_move_stays_on_the_line(limits):
    q0 = np.array([0.1, -0.4, 0.3, 1.0, -1.2, 0.5])
    q1 = np.array([0.9, 0.2, -0.6, 1.1, 0.8, -2.0])
    tp = approach_move(q0, q1, limits)
    check_trajectory(tp, np.vstack([q0, q1]), limits)
    q = tp.evaluate(np.arange(0.0, tp.duration, 1e-3))[0]
    sigma = (q - q0) @ (q1 - q0) / np.dot(q1 - q0, q1 - q0)
    deviation = q - (q0 + sigma[:, None] * (q1 - q0))
    assert np.max(np.abs(deviation)) < 1e-9
    assert np.all(np.diff(sigma) >= -1e-12)
    assert tp.duration >= tp.time_optimal_duration


def test_approach_move_of_zero_length(limits):
    q = np.full(6, 0.25)
    tp = approach_move(q, q, limits)
    assert tp.duration == 0.0
    np.testing.assert_array_equal(tp.waypoint_times, [0.0, 0.0])


def test_concatenate(limits):
    qs = smooth_path(60, 8)
    start = qs[0] + np.array([0.3, -0.2, 0.1, 0.0, 0.4, -0.3])
    a = approach_move(start, qs[0], limits)
    b = time_parameterize(qs, limits)
    joined = concatenate(a, b)
    assert joined.duration == pytest.approx(a.duration + b.duration, rel=1e-15)
    np.testing.assert_allclose(
        joined.waypoint_times, np.concatenate([a.waypoint_times, b.waypoint_times + a.duration])
    )
    check_trajectory(joined, np.vstack([start, qs[0], qs]), limits)
    t = np.linspace(0.0, b.duration, 7)
    for joined_value, b_value in zip(joined.evaluate(t + a.duration), b.evaluate(t), strict=True):
        np.testing.assert_allclose(joined_value, b_value, atol=1e-12)
    with pytest.raises(TimingError):
        concatenate(b, a)


def random_case(seed: int) -> tuple[np.ndarray, Limits]:
    """Returns a seeded random joint path (m, 6) and limits: smooth, cornered or dense."""
    rng = np.random.default_rng(1000 + seed)
    kind = seed % 3
    if kind == 0:
        qs = smooth_path(int(rng.integers(8, 60)), seed, amplitude=float(rng.uniform(0.2, 1.5)))
    elif kind == 1:
        # A polyline with sharp corners, densely sampled (like IK samples of a Cartesian path).
        corners = rng.normal(0.0, 0.6, (int(rng.integers(3, 6)), 6))
        legs = [
            np.linspace(a, b, int(rng.integers(5, 25)), endpoint=False)
            for a, b in zip(corners[:-1], corners[1:], strict=True)
        ]
        qs = np.vstack([*legs, corners[-1:]])
    else:
        qs = smooth_path(int(rng.integers(150, 400)), seed, amplitude=float(rng.uniform(0.1, 0.8)))
        qs += rng.normal(0.0, 1e-5, qs.shape)  # IK-like noise on dense samples
    scale = rng.uniform(0.5, 2.0, 6)
    jerk_per_acc = rng.choice([5.0, 20.0, 50.0])  # a/j from 0.2 s (test limits) to 20 ms
    limits = Limits(
        q_min=np.full(6, -10.0),
        q_max=np.full(6, 10.0),
        v_max=V_MAX * scale,
        a_max=A_MAX * scale,
        j_max=A_MAX * scale * jerk_per_acc * rng.uniform(0.8, 1.25, 6),
    )
    return qs, limits


@pytest.mark.parametrize("seed", range(24))
def test_no_limit_violation_on_random_paths_at_10_khz(seed):
    # The guarantee holds between any check samples, not only on the ones the planner used:
    # hunt for violations on a 10 kHz grid (offset from the planner's own) and at every
    # waypoint time and just before and after it (the jerk may jump there).
    qs, limits = random_case(seed)
    tp = time_parameterize(qs, limits)
    sides = np.clip(np.concatenate([tp.waypoint_times - 1e-9, tp.waypoint_times + 1e-9]),
                    0.0, tp.duration)
    t = np.concatenate([np.arange(0.37e-4, tp.duration, 1e-4), tp.waypoint_times, sides,
                        tp.times])
    q, qd, qdd, qddd = tp.evaluate(t)
    assert np.max(np.abs(qd) / limits.v_max) <= 1.0 + TOL
    assert np.max(np.abs(qdd) / limits.a_max) <= 1.0 + TOL
    assert np.max(np.abs(qddd) / limits.j_max) <= 1.0 + TOL
    np.testing.assert_allclose(tp.evaluate(tp.waypoint_times)[0], qs, rtol=0, atol=1e-9)


def test_time_warp_agrees_with_scipy_bspline():
    # Two implementations of one uniform cubic B-spline k(t) and its integral: the warp's
    # closed form per cell and scipy's BSpline on the same knots and coefficients.
    from scipy.interpolate import BSpline

    from planner.time_warp import TimeWarp

    rng = np.random.default_rng(3)
    warp = TimeWarp(2.37, 0.1)
    warp.coef = 1.0 + rng.uniform(0.0, 3.0, warp.coef.size)
    n = warp.coef.size - 3
    knots = warp.h * np.arange(-3, n + 4)
    spline = BSpline(knots, warp.coef, 3, extrapolate=False)
    anti = spline.antiderivative()
    t = np.concatenate([np.linspace(0.0, warp.duration, 1001), warp.h * np.arange(n + 1)])
    t = np.clip(t, 0.0, warp.duration)
    k, dk, ddk = warp.rates(t)
    np.testing.assert_allclose(k, spline(t), rtol=1e-12)
    np.testing.assert_allclose(dk, spline.derivative(1)(t), rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(ddk, spline.derivative(2)(t), rtol=1e-10, atol=1e-7)
    np.testing.assert_allclose(warp.new_time(t), anti(t) - anti(0.0), rtol=1e-12, atol=1e-14)
    assert warp.new_duration == pytest.approx(float(anti(warp.duration) - anti(0.0)), rel=1e-13)
    # old_time inverts new_time.
    np.testing.assert_allclose(warp.old_time(warp.new_time(t)), t, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", [4, 13])
def test_limits_hold_on_both_sides_of_every_waypoint(seed):
    # Where the path is only C2 (pieces pulled inside the position limits), its third
    # derivative, hence the jerk, jumps at waypoints; a check exactly at the waypoint time sees
    # one side only. Both sides must hold.
    qs = smooth_path(12, seed, amplitude=1.5)
    limits = make_limits(q_min=qs.min(axis=0) - 0.5, q_max=qs.max(axis=0))
    tp = time_parameterize(qs, limits)
    offsets = np.array([-1e-7, -1e-9, 0.0, 1e-9, 1e-7])
    t = np.clip((tp.waypoint_times[:, None] + offsets).ravel(), 0.0, tp.duration)
    _, qd, qdd, qddd = tp.evaluate(t)
    assert np.max(np.abs(qd) / limits.v_max) <= 1.0 + TOL
    assert np.max(np.abs(qdd) / limits.a_max) <= 1.0 + TOL
    assert np.max(np.abs(qddd) / limits.j_max) <= 1.0 + TOL


def test_only_exact_waypoints_are_passed(limits):
    # A joint polygon sampled densely (14 samples per leg, like IK samples of a Cartesian
    # polygon): passing only the corners gives a smoother path and a shorter trajectory,
    # which still meets every requirement at the corners it passes.
    u = np.linspace(0.0, 2.0 * np.pi, 25)
    corners = 0.5 * np.stack([np.cos(u + k) * (1 + 0.2 * k) for k in range(6)], axis=1)
    legs = [np.linspace(a, b, 14, endpoint=False) for a, b in zip(corners[:-1], corners[1:],
                                                                     strict=True)]
    qs = np.vstack([*legs, corners[-1:]])
    exact = np.zeros(qs.shape[0], dtype=bool)
    exact[::14] = True
    every = time_parameterize(qs, limits)
    some = time_parameterize(qs, limits, exact=exact)
    check_trajectory(replace(some, waypoint_times=some.waypoint_times[exact]), qs[exact], limits)
    assert some.duration < 0.8 * every.duration
    assert some.waypoint_times.shape == (qs.shape[0],)
    assert np.all(np.diff(some.waypoint_times) >= 0.0)
    # The samples it does not pass it passes near (here within 0.01 rad: the legs are
    # straight, the corners gentle).
    q_near = some.evaluate(some.waypoint_times[~exact])[0]
    assert np.max(np.abs(q_near - qs[~exact])) < 0.01
    # All exact is the default.
    same = time_parameterize(qs, limits, exact=np.ones(qs.shape[0], dtype=bool))
    assert same.duration == every.duration
    np.testing.assert_array_equal(same.waypoint_times, every.waypoint_times)
    with pytest.raises(TimingError):
        time_parameterize(qs, limits, exact=exact[:-1])


@pytest.mark.parametrize("seed", range(6))
def test_time_optimal_speed_is_toppras_own(seed):
    """planner.topp drives toppra's seidel solver itself: the speeds must be bit for bit those
    of toppra's TOPPRA.compute_parameterization on the same path and gridpoints."""
    import toppra
    import toppra.algorithm

    from planner import topp
    from planner.joint_path import build_path
    from planner.timing import TOPP_GRIDPOINTS

    rng = np.random.default_rng(seed)
    qs = smooth_path(int(rng.integers(8, 120)), seed, amplitude=float(rng.uniform(0.2, 2.0)))
    limits = make_limits()
    if seed % 2:
        limits = replace(limits, v_max=V_MAX * rng.uniform(0.1, 1.0, 6),
                         a_max=A_MAX * rng.uniform(0.05, 1.0, 6))  # fmt: skip
    path = build_path(qs, limits, lambda k: k)
    n_sub = max(1, int(np.ceil(TOPP_GRIDPOINTS / (qs.shape[0] - 1))))
    grid = np.linspace(path.s[:-1], path.s[1:], n_sub + 1, axis=1)[:, :-1].ravel()
    grid = np.append(grid, path.s[-1])
    x = topp.max_path_speed_squared(grid, path, limits.v_max, limits.a_max)
    instance = toppra.algorithm.TOPPRA(
        [toppra.constraint.JointVelocityConstraint(limits.v_max),
         toppra.constraint.JointAccelerationConstraint(limits.a_max)],
        topp._CallablePath(path, float(grid[-1]), 6), gridpoints=grid,
        solver_wrapper="seidel", parametrizer="ParametrizeConstAccel",
    )  # fmt: skip
    _, sd, _ = instance.compute_parameterization(0.0, 0.0)[:3]
    assert np.array_equal(x, np.maximum(sd, 0.0) ** 2)


@pytest.mark.parametrize("seed", range(4))
def test_jerk_bounded_seed_is_below_toppra_and_reachable(seed: int) -> None:
    """The jerk-capped seed of the time law: never above TOPP-RA's speeds, within the cap
    j / |p3| at every gridpoint, and reachable by TOPP-RA's discretisation (u constant on each
    interval, |p1 u + p2 x| <= a at its start), judged from the definitions here."""
    from planner import topp
    from planner.joint_path import build_path
    from planner.smoothed_law import jerk_bounded_speeds

    # A dense, sharply turning path (a kink rounded over a few knots), as a small blend gives.
    qs = smooth_path(40, seed, amplitude=1.0)
    qs[20:] += np.linspace(0.0, 0.5, 20)[:, None] * np.random.default_rng(seed).normal(size=6)
    limits = make_limits()
    path = build_path(qs, limits, lambda k: k)
    grid = np.unique(np.concatenate([path.s, np.linspace(0.0, path.s[-1], 301)]))
    x = topp.max_path_speed_squared(grid, path, limits.v_max, limits.a_max)
    p1, p2, p3 = path(grid, 1), path(grid, 2), path(grid, 3)
    y = jerk_bounded_speeds(p1, p2, p3, np.diff(grid), x, limits.a_max, limits.j_max)
    cap = np.min((limits.j_max / np.abs(p3)) ** (2.0 / 3.0), axis=1)
    assert np.any(cap < x)  # the cap binds somewhere: the test can fail
    assert np.all(y <= x) and y[0] == 0.0 and y[-1] == 0.0
    assert np.all(y[1:-1] > 0.0)
    assert np.all(y <= cap * (1 + 1e-12))
    u = np.diff(y) / (2.0 * np.diff(grid))
    acc = np.abs(p1[:-1] * u[:, None] + p2[:-1] * y[:-1, None])
    assert np.max(acc / limits.a_max) <= 1.0 + 1e-9
