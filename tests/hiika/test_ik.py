"""IK properties on seeded random and near-singular poses, with EAIK as the independent oracle."""

from __future__ import annotations

import numpy as np
import pytest

import hiika
from hiika.core import ORIENTATION_TOL, POSITION_TOL

from .conftest import near_singular, recovery_tol, wrapped

EXACT = ("hiika", "analytic")


SINGLE = ("q4=0", "q2=pi", "q5=-pi/2")


@pytest.fixture(scope="module")
def poses(robot, random_q):
    """Random configurations plus 300 near each singular set, and their poses."""
    sets = near_singular(robot, 300, seed=7)
    q = np.concatenate([random_q, *(sets[k] for k in SINGLE)])
    return q, hiika.forward_kinematics(robot, q)


DOUBLE = ("q4=0,q5=-pi/2", "q2=pi,q5=-pi/2", "q2=pi,q4=0")


@pytest.mark.parametrize("method", EXACT)
@pytest.mark.parametrize("seed", [8, 21, 22])
def test_near_two_singular_sets_at_once_every_branch_is_exact(robot, method, seed):
    # Within 1e-8..1e-1 rad of two singular sets at once (q2 often exactly at its limit, pi).
    # Seeds 21 and 22 are the completeness sweep's: 12 + 337 of these poses used to lose slots,
    # exact solutions a hair outside a limit that the clip into the limits spoilt, candidates
    # whose Newton refinement stopped before its (linear, near a singular root) convergence, and
    # slots whose own candidate failed although the partner branch coincides with them.
    sets = near_singular(robot, 300 if seed == 8 else 2000, seed=seed)
    q = np.concatenate([sets[k] for k in DOUBLE])
    T = hiika.forward_kinematics(robot, q)
    res = hiika.solve_ik(robot, T, method=method)
    assert res.exists.all(), f"{method}: {np.count_nonzero(~res.exists)} empty slots"
    assert all(r == "" for r in res.reason)
    assert np.max(res.position_error) <= POSITION_TOL
    assert np.max(res.orientation_error) <= ORIENTATION_TOL
    # Independently of the solvers' own check (compiled FK, the in-place mapping).
    fk = hiika.forward_kinematics(robot, res.q.reshape(-1, 6))
    dp, dr = hiika.pose_errors(fk, np.repeat(T, 8, axis=0))
    assert np.max(dp) <= POSITION_TOL and np.max(dr) <= ORIENTATION_TOL
    # In-limit solutions lie inside the limits themselves, not only within the tolerance band.
    inside = (res.q >= robot.q_min) & (res.q <= robot.q_max)
    assert inside.all(axis=2)[res.within_limits].all()


@pytest.fixture(scope="module", params=EXACT)
def solved(request, robot, poses):
    q, T = poses
    return request.param, hiika.solve_ik(robot, T, method=request.param)


def test_every_solution_is_exact_and_every_slot_is_filled(solved):
    method, res = solved
    assert res.batched and res.q.shape[1:] == (8, 6)
    assert res.exists.all(), f"{method}: {np.count_nonzero(~res.exists)} empty slots"
    assert np.nanmax(res.position_error) <= POSITION_TOL
    assert np.nanmax(res.orientation_error) <= ORIENTATION_TOL
    assert np.all(np.isfinite(res.q[res.exists]))


def test_the_original_configuration_is_among_the_solutions(solved, poses):
    method, res = solved
    q, _ = poses
    dist = np.nanmax(np.abs(wrapped(res.q - q[:, None, :])), axis=2)
    best = np.nanmin(dist, axis=1)
    tol = recovery_tol(q)
    missed = np.nonzero(best > tol)[0]
    assert missed.size == 0, f"{method}: not recovered at {missed[:5]}: {best[missed[:5]]}"


def test_solution_set_equals_eaiks_on_generic_poses(solved, poses, eaik_robot):
    method, res = solved
    q, T = poses
    generic = recovery_tol(q) < 1e-6
    checked = 0
    for i in np.nonzero(generic)[0][:2000]:
        sol = eaik_robot.IK(T[i])
        Q = np.asarray(sol.Q)[~np.asarray(sol.is_LS, dtype=bool)]
        assert Q.shape[0] == 8
        ours = res.q[i][res.exists[i]]
        d = np.max(np.abs(wrapped(ours[:, None, :] - Q[None, :, :])), axis=2)
        tol = 1e-7
        assert np.all(d.min(axis=1) < tol), f"{method} pose {i}: a solution EAIK lacks"
        assert np.all(d.min(axis=0) < tol), f"{method} pose {i}: misses an EAIK solution"
        checked += 1
    assert checked >= 1500


def test_within_limits_flags_are_right(solved, robot):
    method, res = solved
    q = res.q[res.exists]
    # Independent check: some 2*pi-equivalent of every joint lies within the limits.
    turns = np.arange(-3, 4)[:, None, None] * 2 * np.pi
    fits = ((q + turns >= robot.q_min - 1e-9) & (q + turns <= robot.q_max + 1e-9)).any(axis=0)
    expected = fits.all(axis=1)
    np.testing.assert_array_equal(res.within_limits[res.exists], expected)
    # and the returned angles themselves are the in-limit equivalents
    assert robot.within_limits(q[expected]).all()

def test_a_generic_in_limit_configuration_keeps_an_in_limit_solution(solved, poses):
    # Away from singular sets the configuration that made the pose is returned, within limits.
    # (At a singular set the representative of a self-motion family may sit outside them.)
    method, res = solved
    q, _ = poses
    generic = recovery_tol(q) < 1e-6
    assert res.within_limits[generic].sum(axis=1).min() >= 1


def test_hiika_and_analytic_agree_slot_by_slot(robot, poses):
    q, T = poses
    a = hiika.solve_ik(robot, T, method="analytic")
    h = hiika.solve_ik(robot, T, method="hiika")
    d = np.max(np.abs(wrapped(a.q - h.q)), axis=2)
    generic = recovery_tol(q) < 1e-6
    assert np.all(d[generic] < 1e-7)


def test_batch_and_single_calls_agree(robot, poses):
    q, T = poses
    batch = hiika.solve_ik(robot, T[:20])
    for i in range(20):
        one = hiika.solve_ik(robot, T[i])
        assert one.q.shape == (8, 6) and not one.batched
        np.testing.assert_allclose(one.q, batch.q[i], atol=1e-12, equal_nan=True)
        np.testing.assert_array_equal(one.within_limits, batch.within_limits[i])


def test_slots_keep_their_identity_along_a_smooth_path(robot):
    # A smooth joint-space path far from singular sets: each slot's solution moves smoothly.
    s = np.linspace(0, 1, 200)[:, None]
    q = np.array([0.5, 2.2, 0.8, 0.7, -1.0, -1.2]) + s * np.array([0.6, 0.4, 0.9, 0.5, 0.8, 0.6])
    res = hiika.solve_ik(robot, hiika.forward_kinematics(robot, q))
    step = np.abs(wrapped(np.diff(res.q, axis=0))).max(axis=(0, 2))
    assert np.all(step < 0.1), step


def test_seed_picks_2pi_equivalents_and_is_honoured(robot, random_q):
    T = hiika.forward_kinematics(robot, random_q[:50])
    res = hiika.solve_ik(robot, T, seed=random_q[:50])
    d = np.nanmax(np.abs(wrapped(res.q - random_q[:50, None, :])), axis=2)
    assert np.all(np.nanmin(d, axis=1) < 1e-7)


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
