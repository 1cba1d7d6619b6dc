"""A start from a moving robot: Ruckig's state-to-state approach move, its checks, its start.

References are independent of the code under test: Ruckig's own ``Trajectory.at_time``, finite
differences of the samples, the limits themselves, and the physics of stopping (no move stops
a joint moving at v within less than v^2 / (2 a_max)).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import ruckig

from planner.motion import START_TOLERANCE, approach_to, check_start_state
from planner.process import Start
from planner.ruckig_move import state_to_state
from planner.timing import approach_move
from planner.types import InvalidRequest, Limits, PlanOptions, TimingError

V_MAX = np.array([2.0, 2.0, 2.5, 3.0, 3.0, 3.5])
A_MAX = np.array([5.0, 5.0, 6.0, 8.0, 8.0, 10.0])
J_MAX = np.array([25.0, 25.0, 30.0, 40.0, 40.0, 50.0])
Q_LIM = 3.0  # position limits +-3 rad
TOL = 1e-9  # |value| / limit <= 1 + TOL
CHECK = 1e-3  # the dense check period [s], 1 kHz


@pytest.fixture
def limits() -> Limits:
    """The test limits, position limits +-3 rad."""
    return Limits(np.full(6, -Q_LIM), np.full(6, Q_LIM), V_MAX.copy(), A_MAX.copy(),
                  J_MAX.copy())  # fmt: skip


def moving_start(rng: np.random.Generator, *, positions: float = 1.5) -> Start:
    """A seeded random start within the limits that a jerk-limited move can hold.

    Velocities up to 90 % of their limit, accelerations up to 90 % of theirs but no more than
    stopping them at full jerk lets the velocity stay within its limit (v + a|a|/(2j) <= v_max).
    """
    q = rng.uniform(-positions, positions, 6)
    v = rng.uniform(-0.9, 0.9, 6) * V_MAX
    # Room left for the acceleration: |a| <= sqrt(2 j (v_max - v sign(a))).
    a = rng.uniform(-0.9, 0.9, 6) * A_MAX
    room = np.sqrt(2.0 * J_MAX * (V_MAX - v * np.sign(a)))
    a = np.sign(a) * np.minimum(np.abs(a), 0.9 * room)
    return Start(q, v, a)


def ruckig_reference(start: Start, target: np.ndarray, limits: Limits,
                     sync: ruckig.Synchronization) -> ruckig.Trajectory:  # fmt: skip
    """Ruckig's own trajectory of the same move, computed here."""
    otg, inp, trajectory = ruckig.Ruckig(6), ruckig.InputParameter(6), ruckig.Trajectory(6)
    inp.current_position = list(start.positions)
    inp.current_velocity = list(start.velocities)
    inp.current_acceleration = list(start.accelerations)
    inp.target_position = list(target)
    inp.max_velocity, inp.max_acceleration = list(limits.v_max), list(limits.a_max)
    inp.max_jerk = list(limits.j_max)
    inp.synchronization = sync
    assert otg.calculate(inp, trajectory).value >= 0
    return trajectory


@pytest.mark.parametrize("seed", range(12))
def test_moving_approach_starts_at_the_start_holds_the_limits_and_ends_at_rest(limits, seed):
    rng = np.random.default_rng(100 + seed)
    start = check_start_state(moving_start(rng), limits)
    target = rng.uniform(-1.5, 1.5, 6)
    tp = approach_move(start.positions, target, limits, sample_period=0.004,
                       start_velocity=start.velocities,
                       start_acceleration=start.accelerations)  # fmt: skip
    # The first sample and the evaluator at 0 are the start state.
    q, qd, qdd, _ = tp.evaluate(np.array([0.0]))
    for got, sample, want in ((q, tp.positions, start.positions),
                              (qd, tp.velocities, start.velocities),
                              (qdd, tp.accelerations, start.accelerations)):  # fmt: skip
        np.testing.assert_allclose(got[0], want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sample[0], want, rtol=0, atol=1e-12)
    assert tp.times[0] == 0.0 and tp.times[-1] == tp.duration
    # Ends at rest at the target, and gets there continuously (Ruckig's own precision).
    q, qd, qdd, _ = tp.evaluate(np.array([tp.duration, tp.duration + 1.0]))
    np.testing.assert_array_equal(q, [target, target])
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    np.testing.assert_allclose(tp.positions[-1], target, rtol=0, atol=0)
    before = tp.evaluate(np.array([tp.duration * (1.0 - 1e-12)]))
    np.testing.assert_allclose(before[0][0], target, rtol=0, atol=1e-8)
    np.testing.assert_allclose(before[1][0], 0.0, rtol=0, atol=1e-9)
    # Every limit on the 1 kHz grid (and at the samples).
    t = np.unique(np.concatenate([np.arange(0.0, tp.duration, CHECK), tp.times]))
    q, qd, qdd, qddd = tp.evaluate(t)
    assert np.all(q >= limits.q_min) and np.all(q <= limits.q_max)
    assert np.max(np.abs(qd) / limits.v_max) <= 1.0 + TOL
    assert np.max(np.abs(qdd) / limits.a_max) <= 1.0 + TOL
    assert np.max(np.abs(qddd) / limits.j_max) <= 1.0 + TOL
    # Jerk by differences of the accelerations (mean value theorem: |dqdd| <= j_max dt).
    dt = np.diff(t)[:, None]
    assert np.all(np.abs(np.diff(qdd, axis=0)) <= limits.j_max * dt * (1.0 + TOL) + 1e-12)
    # The velocities and accelerations are the derivatives of the positions and velocities:
    # central differences on the uniform 1 kHz grid, whose error is at most j h^2 / 6 and
    # j h / 2 for a jerk bounded by j.
    h = CHECK
    tu = np.arange(h, tp.duration - h, h)
    qm, qdm = tp.evaluate(tu - h)[:2]
    q0, qd0, qdd0 = tp.evaluate(tu)[:3]
    qp, qdp = tp.evaluate(tu + h)[:2]
    assert np.all(np.abs((qp - qm) / (2 * h) - qd0) <= limits.j_max * h**2 / 6 + 1e-9)
    assert np.all(np.abs((qdp - qdm) / (2 * h) - qdd0) <= limits.j_max * h / 2 + 1e-9)
    # The output samples are the exact state.
    for sampled, exact in zip((tp.positions, tp.velocities, tp.accelerations, tp.jerks),
                              tp.evaluate(tp.times), strict=True):  # fmt: skip
        np.testing.assert_array_equal(sampled, exact)
    np.testing.assert_array_equal(tp.waypoint_times, [0.0, tp.duration])


def test_moving_start_on_the_target_still_needs_a_move(limits):
    q = np.array([0.3, -0.2, 0.5, 0.0, 1.0, -1.0])
    v = np.array([0.5, 0.0, 0.0, 0.0, 0.0, -0.2])
    tp = approach_move(q, q, limits, start_velocity=v, start_acceleration=np.zeros(6))
    # Moving at v, the joint cannot turn back in less than v / a_max.
    assert tp.duration > 2 * np.max(np.abs(v) / limits.a_max)
    np.testing.assert_allclose(tp.velocities[0], v, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tp.positions[-1], q)
    np.testing.assert_array_equal(tp.velocities[-1], 0.0)
    # Ruckig's own duration from a moving start (there is no line to time).
    assert tp.time_optimal_duration == tp.duration


@pytest.mark.parametrize(
    "case",
    ["random", "beyond_velocity", "beyond_acceleration", "overshoots_velocity", "on_target"],
)
def test_evaluate_reproduces_ruckig(limits, case):
    """The move equals Ruckig's own trajectory, brake pre-phases included (a start beyond a
    limit, or one inside them whose acceleration carries the velocity beyond its limit)."""
    rng = np.random.default_rng(7)
    start = moving_start(rng)
    v, a = start.velocities.copy(), start.accelerations.copy()
    if case == "beyond_velocity":
        v[1] = 1.3 * V_MAX[1]
    elif case == "beyond_acceleration":
        a[3] = -1.4 * A_MAX[3]
    elif case == "overshoots_velocity":
        # Within every limit, but v + a^2 / (2 j) > v_max: Ruckig must brake.
        v[2], a[2] = 0.9 * V_MAX[2], 0.9 * A_MAX[2]
        assert v[2] + a[2] ** 2 / (2 * J_MAX[2]) > V_MAX[2]
    start = Start(start.positions, v, a)
    target = start.positions.copy() if case == "on_target" else rng.uniform(-1.5, 1.5, 6)
    move = state_to_state(start.positions, v, a, target, limits.v_max, limits.a_max,
                          limits.j_max)  # fmt: skip
    reference = ruckig_reference(start, target, limits, ruckig.Synchronization.Time)
    assert move.duration == reference.duration
    braking = any(p.brake.duration > 0.0 for p in reference.profiles[0])
    assert braking == (case in ("beyond_velocity", "beyond_acceleration",
                                "overshoots_velocity"))  # fmt: skip
    t = np.concatenate([rng.uniform(0.0, move.duration, 500), move.starts.ravel(),
                        np.linspace(0.0, move.duration, 200)])  # fmt: skip
    t = t[t < move.duration]
    q, qd, qdd, _ = move.evaluate(t)
    want = np.array([np.concatenate(reference.at_time(float(ti))) for ti in t])
    np.testing.assert_allclose(q, want[:, :6], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd, want[:, 6:12], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdd, want[:, 12:], rtol=0, atol=1e-9)
    # At the end the move is at rest at the target exactly; Ruckig reaches it to its own
    # precision.
    end = np.concatenate(reference.at_time(move.duration))
    np.testing.assert_allclose(end, np.concatenate([target, np.zeros(12)]), rtol=0, atol=1e-8)
    np.testing.assert_array_equal(move.evaluate(np.array([move.duration]))[0][0], target)


def test_a_start_at_rest_is_the_rest_to_rest_move(limits):
    q0 = np.array([0.1, -0.4, 0.3, 1.0, -1.2, 0.5])
    q1 = np.array([0.9, 0.2, -0.6, 1.1, 0.8, -2.0])
    today = approach_move(q0, q1, limits)
    zeros = approach_move(q0, q1, limits, start_velocity=np.zeros(6),
                          start_acceleration=np.zeros(6))  # fmt: skip
    for name in ("times", "positions", "velocities", "accelerations", "jerks",
                 "waypoint_times"):  # fmt: skip
        assert getattr(today, name).tobytes() == getattr(zeros, name).tobytes(), name
    assert (today.duration, today.time_optimal_duration) == (zeros.duration,
                                                             zeros.time_optimal_duration)
    # Ruckig's phase-synchronised move, computed here.
    reference = ruckig_reference(Start.at_rest(q0), q1, limits, ruckig.Synchronization.Phase)
    assert today.duration == reference.duration
    inside = today.times[:-1]
    want = np.array([reference.at_time(float(t))[0] for t in inside])
    np.testing.assert_allclose(today.positions[:-1], want, rtol=0, atol=1e-9)
    # Through the motion stage: a Start at rest is its positions.
    solved = SimpleNamespace(selection=SimpleNamespace(q=q1[None, :]))
    o = PlanOptions()
    by_start = approach_to(solved, limits, Start.at_rest(q0), o)
    by_positions = approach_to(solved, limits, q0, o)
    assert by_start is not None and by_positions is not None
    assert by_start.positions.tobytes() == today.positions.tobytes()
    assert by_positions.positions.tobytes() == today.positions.tobytes()
    # At rest on the path: no move; moving there: a move.
    near = q1 + 0.5 * START_TOLERANCE
    assert approach_to(solved, limits, Start.at_rest(near), o) is None
    moving = Start(near, np.full(6, 0.1), np.zeros(6))
    tp = approach_to(solved, limits, moving, o)
    assert tp is not None and tp.duration > 0.0
    np.testing.assert_allclose(tp.velocities[0], 0.1, rtol=0, atol=1e-12)


def test_a_start_carried_beyond_a_position_limit_is_refused(limits):
    # Joint 3 moves at 2 rad/s towards its upper limit 0.2 rad away: no move with
    # |acceleration| <= 6 rad/s^2 stops it in less than v^2 / (2 a_max) = 0.33 rad.
    q = np.array([0.0, 0.0, Q_LIM - 0.2, 0.0, 0.0, 0.0])
    v = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    assert v[2] ** 2 / (2 * A_MAX[2]) > 0.2
    with pytest.raises(TimingError) as err:
        approach_move(q, q - 0.5, limits, start_velocity=v, start_acceleration=np.zeros(6))
    assert err.value.stage == "ruckig"
    assert "joint 3" in str(err.value) and "velocity" in str(err.value)
    # With room to stop (more than v^2 / (2 a) + v a / j, a jerk-limited stop's length
    # bound) the same start is fine.
    q[2] = Q_LIM - (v[2] ** 2 / (2 * A_MAX[2]) + v[2] * A_MAX[2] / J_MAX[2]) - 0.01
    tp = approach_move(q, q - 0.5, limits, start_velocity=v, start_acceleration=np.zeros(6))
    t = np.arange(0.0, tp.duration, CHECK)
    assert np.all(tp.evaluate(t)[0] <= limits.q_max)


@pytest.mark.parametrize(
    ("field", "joint", "value", "loc"),
    [
        ("velocities", 2, 1.01 * V_MAX[2], ("start", "velocities", 2)),
        ("velocities", 0, -1.01 * V_MAX[0], ("start", "velocities", 0)),
        ("velocities", 1, np.nan, ("start", "velocities", 1)),
        ("accelerations", 4, -1.01 * A_MAX[4], ("start", "accelerations", 4)),
        ("accelerations", 5, np.inf, ("start", "accelerations", 5)),
        # Within its limit, but stopping it at full jerk carries joint 1 (at 0.9 v_max)
        # beyond its velocity limit: 1.8 + 4.5^2 / 50 = 2.205 > 2.
        ("accelerations", 0, 0.9 * A_MAX[0], ("start", "accelerations", 0)),
    ],
)
def test_invalid_start_states_are_named(limits, field, joint, value, loc):
    v = np.zeros(6)
    v[0] = 0.9 * V_MAX[0]
    a = np.zeros(6)
    (v if field == "velocities" else a)[joint] = value
    with pytest.raises(InvalidRequest) as err:
        check_start_state(Start(np.zeros(6), v, a), limits)
    assert err.value.loc == loc
    assert err.value.errors[0][0] == loc


@pytest.mark.parametrize("field", ["velocities", "accelerations"])
def test_start_states_of_the_wrong_shape_are_named(limits, field):
    arrays = {"velocities": np.zeros(6), "accelerations": np.zeros(6)}
    arrays[field] = np.zeros(5)
    with pytest.raises(InvalidRequest) as err:
        check_start_state(Start(np.zeros(6), **arrays), limits)
    assert err.value.loc == ("start", field)
    arrays[field] = ["fast"] * 6
    with pytest.raises(InvalidRequest) as err:
        check_start_state(Start(np.zeros(6), **arrays), limits)
    assert err.value.loc == ("start", field)


def test_a_valid_start_state_is_returned_as_arrays(limits):
    start = check_start_state(Start([0.1] * 6, [0.5] * 6, [-1.0] * 6), limits)
    for x in (start.positions, start.velocities, start.accelerations):
        assert isinstance(x, np.ndarray) and x.dtype == np.float64 and x.shape == (6,)
    assert start.moving
    # At the limits exactly is within them.
    edge = check_start_state(Start(np.zeros(6), V_MAX.copy(), np.zeros(6)), limits)
    np.testing.assert_array_equal(edge.velocities, V_MAX)
