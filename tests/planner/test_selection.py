"""Branch selection on arrays: DP optimality, anchoring, 2*pi copies, failures with indices."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.ladder import expand_candidates
from planner.path import sample_path
from planner.selection import (
    JointJump,
    NoSolution,
    OutsideLimits,
    SelectionError,
    SingularJump,
    select_dp,
    select_greedy,
)
from planner.step_costs import path_cost

VMAX = np.array([2.0, 2.0, 2.5, 3.0, 3.0, 3.5])
LO = np.full(6, -np.pi)
HI = np.full(6, np.pi)


def ladder_from_joint1(values: np.ndarray, *, lo=LO, hi=HI):
    """A ladder whose candidates differ only in joint 1: values shape (n, S), NaN = empty."""
    n, S = values.shape
    q = np.zeros((n, S, 6))
    q[:, :, 0] = values
    ok = np.isfinite(values)
    q[~ok] = np.nan
    return expand_candidates(q, ok, ok, lo, hi)


def test_dp_beats_greedy_where_greedy_paints_itself_into_a_corner():
    n = 10
    a = np.where(np.arange(n) < 5, 0.0, np.nan)  # branch A ends (leaves the limits) at sample 5
    b = 0.2 + 0.1 * np.minimum(np.arange(n), 5)  # branch B drifts away, then settles
    lad = ladder_from_joint1(np.stack([a, b], axis=1))
    start = np.zeros(6)
    greedy = select_greedy(lad, VMAX, start=start, jump_threshold=0.5)
    dp = select_dp(lad, VMAX, start=start, jump_threshold=0.5)
    assert greedy.jumps == 1 and greedy.max_step[0] == pytest.approx(0.7)
    assert dp.jumps == 0 and dp.max_step.max() <= 0.5
    assert np.all(dp.slot[5:] == 1)  # it left branch A in time
    assert dp.cost < greedy.cost
    with pytest.raises(SelectionError) as err:
        select_greedy(lad, VMAX, start=start, jump_threshold=0.5, allow_jumps=False)
    assert err.value.sample == 5 and err.value.joint == 0


@pytest.mark.parametrize("cost", ["time", "l2"])
def test_dp_is_optimal_against_brute_force(rng, cost):
    for _ in range(20):
        n, S = 5, 3
        q = rng.uniform(-1.0, 1.0, (n, S, 6))
        ok = rng.uniform(size=(n, S)) > 0.2
        ok[:, 0] = True
        q[~ok] = np.nan
        lad = expand_candidates(q, ok, ok, LO, HI)
        start = rng.uniform(-1.0, 1.0, 6)
        w = rng.uniform(0.5, 2.0, 6)
        best = np.inf
        for combo in itertools.product(range(S), repeat=n):
            if not all(ok[k, c] for k, c in enumerate(combo)):
                continue
            qs = q[np.arange(n), combo]
            if np.any(np.abs(np.diff(qs, axis=0)) > 1.5):
                continue
            best = min(best, path_cost(qs, VMAX, start=start, cost=cost, weights=w))
        if np.isfinite(best):
            sel = select_dp(lad, VMAX, start=start, jump_threshold=1.5, cost=cost, weights=w)
            assert sel.cost == pytest.approx(best, rel=1e-12)
            assert np.all(np.abs(np.diff(sel.q, axis=0)) <= 1.5)
        else:
            with pytest.raises(SelectionError):
                select_dp(lad, VMAX, start=start, jump_threshold=1.5, cost=cost, weights=w)


def test_anchoring_picks_the_branch_at_the_start():
    n = 6
    vals = np.stack([np.full(n, 0.0), np.full(n, 1.0)], axis=1)
    lad = ladder_from_joint1(vals)
    for s0, slot in ((0.9, 1), (0.1, 0)):
        start = np.zeros(6)
        start[0] = s0
        assert np.all(select_dp(lad, VMAX, start=start).slot == slot)


def test_two_pi_copies_make_a_turning_joint_continuous():
    n = 80
    true = np.linspace(-2.0, 9.0, n)  # joint 6 turns 1.75 times
    wrapped = np.mod(true + np.pi, 2 * np.pi) - np.pi  # as an IK reports it
    q = np.zeros((n, 1, 6))
    q[:, 0, 5] = wrapped
    ok = np.ones((n, 1), bool)
    lo, hi = LO.copy(), HI.copy()
    lo[5], hi[5] = -4 * np.pi, 4 * np.pi
    lad = expand_candidates(q, ok, ok, lo, hi)
    assert lad.q.shape[1] == 5  # floor(8 pi / 2 pi) + 1 copies of the one slot
    start = np.zeros(6)
    start[5] = -2.0
    sel = select_dp(lad, VMAX, start=start)
    np.testing.assert_allclose(sel.q[:, 5], true, atol=1e-12)
    assert np.all(sel.slot == 0)
    # With a +-pi range the same path must cross the cut: a 2*pi jump, reported where it happens.
    lad_narrow = expand_candidates(q, ok, ok, LO, HI)
    with pytest.raises(JointJump) as err:
        select_dp(lad_narrow, VMAX, start=start)
    first_wrap = int(np.argmax(np.abs(np.diff(wrapped)) > np.pi)) + 1
    assert err.value.sample == first_wrap and err.value.joint == 5
    assert not isinstance(err.value, SingularJump)
    assert err.value.jump == pytest.approx(2 * np.pi - (true[1] - true[0]), abs=1e-9)


def test_copies_respect_the_limits():
    q = np.zeros((1, 1, 6))
    q[0, 0, 0] = 1.0
    ok = np.ones((1, 1), bool)
    lo, hi = LO.copy(), HI.copy()
    lo[0], hi[0] = -2 * np.pi, 1.5 * np.pi  # 1.0 - 2 pi is inside, 1.0 + 2 pi is not
    lad = expand_candidates(q, ok, ok, lo, hi)
    got = np.sort(lad.q[0, lad.valid[0], 0])
    np.testing.assert_allclose(got, [1.0 - 2 * np.pi, 1.0])


def test_failure_kinds_and_sample_index():
    n = 8
    vals = np.stack([np.zeros(n), np.full(n, np.nan)], axis=1)
    q = np.zeros((n, 2, 6))
    q[:, :, 0] = vals
    exists = np.isfinite(vals)
    within = exists.copy()
    exists[6] = False  # sample 6: the IK found nothing
    reasons = tuple("target beyond reach" if k == 6 else "" for k in range(n))
    lad = expand_candidates(
        np.where(exists[..., None], q, np.nan), exists, within & exists, LO, HI, reasons=reasons
    )
    with pytest.raises(NoSolution) as err:
        select_dp(lad, VMAX)
    assert err.value.sample == 6
    assert "target beyond reach" in str(err.value)

    within[3] = False  # sample 3: a solution, but outside the limits
    lad = expand_candidates(q, exists, within & exists, LO, HI)
    with pytest.raises(OutsideLimits) as err:
        select_dp(lad, VMAX)
    assert err.value.sample == 3


def test_singular_jump_is_named():
    n = 6
    vals = np.array([0.0, 0.05, 0.1, 1.2, 1.25, 1.3])[:, None]
    q = np.zeros((n, 1, 6))
    q[:, 0, 2] = vals[:, 0]
    ok = np.ones((n, 1), bool)
    sing = np.zeros((n, 1), np.int64)
    sing[3] = 2  # the elbow singularity: q3 and q5 coupled
    lad = expand_candidates(q, ok, ok, LO, HI, singular=sing)
    with pytest.raises(SingularJump) as err:
        select_dp(lad, VMAX)
    assert err.value.sample == 3 and err.value.joint == 2
    assert "elbow" in str(err.value) and err.value.jump == pytest.approx(1.1)


def test_sample_index_maps_to_the_request_waypoint():
    T = np.stack([np.eye(4)] * 3)
    T[1, 0, 3], T[2, 0, 3] = 0.1, 0.2
    path = sample_path(T, max_step_translation=0.01)  # waypoints at samples 0, 10, 20
    assert [path.request_index(k) for k in (0, 1, 10, 11, 20)] == [0, 1, 1, 2, 2]


def test_large_ladder_is_vectorised(rng):
    n, S = 5000, 8
    base = np.cumsum(rng.normal(0, 0.01, (n, 6)), axis=0)
    q = base[:, None, :] + rng.uniform(-3, 3, (1, S, 6))
    q = np.clip(q, -3.1, 3.1)
    ok = np.ones((n, S), bool)
    lad = expand_candidates(q, ok, ok, LO, HI)
    sel = select_dp(lad, VMAX, start=q[0, 3])
    assert sel.jumps == 0 and np.all(sel.slot == 3)
