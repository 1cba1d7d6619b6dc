"""IK properties on every test arm: seeded random and near-singular poses, EAIK as the oracle.

Every arm of ``tests.arms.ALL_ARMS`` (the paper arm as shipped; base and tool transforms,
theta offsets, other d3/d5, joint ranges over 2*pi), both exact methods. Tolerances are the
README's promise (conftest.PROMISED_*) and, for joint distances, the conditioning bound of
conftest.joint_bound (capped; where it says nothing, tests/hiika/test_near_singular.py compares
solution sets instead).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

import hiika
from tests.arms import ALL_ARMS

from .conftest import (
    assert_within_promise,
    eaik_exact,
    joint_bound,
    near_singular,
    recovery_tol,
    resolvable,
    wrapped,
)
from .oracles import eaik_solver

EXACT = ("hiika", "analytic")
SINGLE = ("q4=0", "q2=pi", "q5=-pi/2")


def perfect_match(close: np.ndarray) -> bool:
    """Whether the boolean (k, m) relation 'row i is close to column j' matches every row to
    its own column (a solution set embedded in another, duplicates counted)."""
    if close.shape[0] == 0:
        return True
    m = maximum_bipartite_matching(csr_matrix(close.astype(np.int8)), perm_type="column")
    return bool(np.all(m >= 0))


@pytest.fixture(scope="module")
def poses(any_arm, arm_q):
    """1,000 random configurations of the arm plus 150 near each single singular set."""
    sets = near_singular(any_arm, 150, seed=7)
    q = np.concatenate([arm_q, *(sets[k] for k in SINGLE)])
    return q, hiika.forward_kinematics(any_arm, q)


@pytest.fixture(scope="module", params=EXACT)
def solved(request, any_arm, poses):
    q, T = poses
    return request.param, hiika.solve_ik(any_arm, T, method=request.param)


def test_every_solution_is_exact_and_every_slot_is_filled(any_arm, solved, poses):
    method, res = solved
    _, T = poses
    assert res.batched and res.q.shape == (T.shape[0], 8, 6)
    assert res.exists.all(), f"{method}: {np.count_nonzero(~res.exists)} empty slots"
    assert all(r == "" for r in res.reason)
    assert np.all(np.isfinite(res.q))
    # By the tests' own FK (frames chained from the DH table, base and tool applied).
    assert_within_promise(any_arm, res, T)


def test_the_original_configuration_is_among_the_solutions(any_arm, solved, poses):
    method, res = solved
    q, _ = poses
    ok = resolvable(any_arm, q)
    # The random draws are nearly all resolvable; the near-singular ones often are not (those
    # are compared as sets in test_near_singular.py). The check must not become vacuous.
    assert ok[:1000].mean() > 0.97 and ok.sum() > 1100
    dist = np.max(np.abs(wrapped(res.q - q[:, None, :])), axis=2)
    best = np.min(dist, axis=1)
    tol = recovery_tol(any_arm, q)
    missed = np.nonzero(ok & (best > tol))[0]
    assert missed.size == 0, f"{method}: not recovered at {missed[:5]}: {best[missed[:5]]}"
    # The slot that recovers an in-limit configuration is flagged within the limits.
    own = np.argmin(dist, axis=1)
    assert res.within_limits[np.arange(q.shape[0]), own][ok].all()


@pytest.fixture(scope="module")
def eaik_sets(any_arm, poses):
    """EAIK's solutions of every other generic random pose, checked exact by our FK.

    Returns ``(index (k,), Q (k, 8, 6), bound (k, 8))``, bound the joint tolerance of each.
    """
    q, T = poses
    bot = eaik_solver(any_arm)
    generic = np.nonzero(joint_bound(any_arm, q[:1000]) < 1e-6)[0]
    assert generic.size > 750
    idx = generic[::2]
    Qs = []
    for i in idx:
        Q, n_returned = eaik_exact(any_arm, bot, T[i])
        assert n_returned == 8 and Q.shape[0] == 8, f"EAIK at pose {i}: {Q.shape[0]} exact"
        Qs.append(Q)
    Q = np.stack(Qs)
    return idx, Q, np.minimum(joint_bound(any_arm, Q.reshape(-1, 6)).reshape(Q.shape[:2]), 1e-6)


def test_solution_set_equals_eaiks_on_generic_poses(solved, eaik_sets):
    method, res = solved
    idx, Q, bound = eaik_sets
    ours = res.q[idx]
    d = np.max(np.abs(wrapped(ours[:, :, None, :] - Q[:, None, :, :])), axis=3)  # (k, 8, 8)
    close = d <= bound[:, None, :]
    # Usually a permutation; otherwise (two EAIK solutions within the bound) a matching.
    perm = (close.sum(axis=1) == 1).all(axis=1) & (close.sum(axis=2) == 1).all(axis=1)
    for j in np.nonzero(~perm)[0]:
        assert perfect_match(close[j]) and perfect_match(close[j].T), (
            f"{method} pose {idx[j]}: the two solution sets differ")


def test_within_limits_flags_are_right(any_arm, solved):
    method, res = solved
    q = res.q[res.exists]
    # Independent check: some 2*pi-equivalent of every joint lies within the limits.
    turns = np.arange(-4, 5)[:, None, None] * 2 * np.pi
    lo, hi = any_arm.q_min, any_arm.q_max
    fits = ((q + turns >= lo - 1e-9) & (q + turns <= hi + 1e-9)).any(axis=0)
    expected = fits.all(axis=1)
    assert 0.05 < expected.mean() < 0.95  # both kinds occur
    np.testing.assert_array_equal(res.within_limits[res.exists], expected)
    # and the returned angles of an in-limit solution are the in-limit equivalents
    assert ((q[expected] >= lo - 1e-9) & (q[expected] <= hi + 1e-9)).all()


def test_hiika_and_analytic_agree_slot_by_slot(any_arm, poses):
    # Two independent solvers, the same branch in the same slot, to the conditioning of the pose.
    q, T = poses
    a = hiika.solve_ik(any_arm, T, method="analytic")
    h = hiika.solve_ik(any_arm, T, method="hiika")
    ok = resolvable(any_arm, q)
    np.testing.assert_array_equal(a.exists[ok], h.exists[ok])
    np.testing.assert_array_equal(a.within_limits[ok], h.within_limits[ok])
    d = np.max(np.abs(wrapped(a.q[ok] - h.q[ok])), axis=2)  # (k, 8)
    bound = recovery_tol(any_arm, a.q[ok].reshape(-1, 6)).reshape(d.shape)
    bad = np.argwhere(d > bound)
    assert bad.size == 0, f"slots differ at {bad[:5]}: {d[tuple(bad[:5].T)]}"
    assert np.median(d) < 1e-12  # both are exact to rounding on generic poses


@pytest.mark.parametrize("method", EXACT)
def test_batch_and_single_calls_agree(any_arm, arm_q, method):
    q = arm_q[:12]
    T = hiika.forward_kinematics(any_arm, q)
    for seed in (None, q[::-1]):
        batch = hiika.solve_ik(any_arm, T, method=method, seed=seed)
        for i in range(q.shape[0]):
            one = hiika.solve_ik(any_arm, T[i], method=method,
                                 seed=None if seed is None else seed[i])
            assert one.q.shape == (8, 6) and not one.batched
            np.testing.assert_allclose(one.q, batch.q[i], atol=1e-12, equal_nan=True)
            np.testing.assert_array_equal(one.exists, batch.exists[i])
            np.testing.assert_array_equal(one.within_limits, batch.within_limits[i])
            np.testing.assert_array_equal(one.singular, batch.singular[i])
            one_b = batch[i]
            np.testing.assert_array_equal(one_b.q, batch.q[i])


def test_seed_picks_2pi_equivalents_and_is_honoured(any_arm, arm_q):
    # Seeded by the configuration itself (shifted by whole turns): it comes back, and each
    # in-limit joint angle is the in-limit 2*pi-equivalent nearest the seed.
    q = arm_q[:200]
    rng = np.random.default_rng(5)
    seed = q + 2 * np.pi * rng.integers(-2, 3, size=q.shape)
    res = hiika.solve_ik(any_arm, hiika.forward_kinematics(any_arm, q), seed=seed)
    d = np.nanmax(np.abs(wrapped(res.q - q[:, None, :])), axis=2)
    ok = resolvable(any_arm, q)
    assert np.all(np.nanmin(d, axis=1)[ok] <= recovery_tol(any_arm, q)[ok])
    lo, hi = any_arm.q_min, any_arm.q_max
    turns = np.arange(-4, 5)[:, None, None, None] * 2 * np.pi
    cand = res.q[None] + turns  # (9, n, 8, 6)
    inside = (cand >= lo - 1e-9) & (cand <= hi + 1e-9)
    gap = np.where(inside, np.abs(cand - seed[None, :, None, :]), np.inf).min(axis=0)
    got = np.abs(res.q - seed[:, None, :])
    sel = res.within_limits
    assert np.all(got[sel] <= gap[sel] + 1e-9)


SEEDS = {
    "whole-turns": lambda rng, q: q + 2 * np.pi * rng.integers(-15, 16, size=q.shape),
    "uniform-100": lambda rng, q: rng.uniform(-100.0, 100.0, size=q.shape),
    "plus-minus-100": lambda rng, q: 100.0 * rng.choice([-1.0, 1.0], size=q.shape),
    "uniform-1000": lambda rng, q: rng.uniform(-1e3, 1e3, size=q.shape),
    "1000": lambda rng, q: np.full(q.shape, 1e3),
    "zero": lambda rng, q: np.zeros(q.shape),
}


@pytest.mark.parametrize("method", EXACT)
@pytest.mark.parametrize("kind", list(SEEDS))
def test_within_limits_does_not_depend_on_the_seed(any_arm, arm_q, method, kind):
    # The seed chooses among 2*pi-equivalents (and the free joint at a singular set); which
    # solutions lie within the limits, and the solutions modulo 2*pi, are the pose's alone.
    # Seeds up to 1e3 rad (the largest limit an arm may have). Larger seeds cost digits:
    # see the report of issue 9 (at 1e7 rad most branches are lost).
    q = arm_q[:300]
    T = hiika.forward_kinematics(any_arm, q)
    ok = resolvable(any_arm, q)
    seed = SEEDS[kind](np.random.default_rng(9), q)
    base = hiika.solve_ik(any_arm, T, method=method)
    res = hiika.solve_ik(any_arm, T, method=method, seed=seed)
    assert res.exists[ok].all()
    assert_within_promise(any_arm, res, T)
    np.testing.assert_array_equal(res.within_limits[ok], base.within_limits[ok])
    d = np.max(np.abs(wrapped(res.q[ok] - base.q[ok])), axis=2)
    assert np.all(d <= recovery_tol(any_arm, base.q[ok].reshape(-1, 6)).reshape(d.shape))
    inl = res.q[res.within_limits]
    assert ((inl >= any_arm.q_min - 1e-9) & (inl <= any_arm.q_max + 1e-9)).all()


def test_unreachable_poses_report_why(robot):
    T = np.eye(4)
    T[:3, 3] = [2.0, 0, 0]
    res = hiika.solve_ik(robot, T)
    assert res.n_solutions == 0 and "too far" in res.reason
    T06 = np.eye(4)
    T06[:3, 3] = [0.01, 0.0, 0.0]  # wrist 1 cm from the shoulder, minimum |d5 - d3| = 2.77 cm
    T = T06 @ robot.T_6_tool
    res = hiika.solve_ik(robot, T)
    assert res.n_solutions == 0 and "too near" in res.reason
    for method in ("hiika", "analytic", "paper"):
        assert hiika.solve_ik(robot, np.stack([T, T]), method=method).n_solutions.sum() == 0


def test_orientation_that_cannot_be_reached_is_reported(robot):
    # Wrist point reachable, but z6 along the line O-W: the elbow plane misses the sphere.
    q = np.array([0.5, 2.0, 1.0, 0.6, -1.0, -1.0])
    T = hiika.forward_kinematics(robot, q)
    T06 = T @ np.linalg.inv(robot.T_6_tool)
    W = T06[:3, 3]
    z = W / np.linalg.norm(W)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    T06[:3, :3] = R
    res = hiika.solve_ik(robot, T06 @ robot.T_6_tool)
    assert res.n_solutions == 0
    assert "orientation not reachable" in res.reason


@pytest.mark.parametrize("name", ALL_ARMS)
def test_poses_out_of_reach_of_a_transformed_arm_are_empty(name):
    # Beyond the reach of the arm wherever its base sits: no slot, a reason, in every method.
    from tests.arms import arm

    r = arm(name)
    T = r.T_world_base.copy()
    T[:3, 3] += 2.5  # 4.3 m from the base origin; no test arm reaches 1 m
    for method in EXACT:
        res = hiika.solve_ik(r, T, method=method)
        assert res.n_solutions == 0 and "too far" in res.reason
