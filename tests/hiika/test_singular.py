"""Exactly singular poses: exact representatives, flagged, never a dropped branch."""

from __future__ import annotations

import numpy as np
import pytest

import hiika
from hiika import ELBOW, SHOULDER, WRIST
from tests.arms import ALL_ARMS, arm

from .conftest import PROMISED_ORIENTATION, PROMISED_POSITION, assert_within_promise, wrapped

CASES = {
    "q4=0": (np.array([0.7, 2.1, 1.1, 0.0, -1.2, -0.9]), ELBOW),
    "q2=pi": (np.array([0.7, np.pi, 1.1, 0.8, -1.2, -0.9]), SHOULDER),
    "q5=-pi/2": (np.array([0.7, 2.1, 1.1, 0.8, -np.pi / 2, -0.9]), WRIST),
}


@pytest.mark.parametrize("name", ALL_ARMS)
@pytest.mark.parametrize("method", ["hiika", "analytic"])
@pytest.mark.parametrize("case", list(CASES))
def test_singular_pose_gives_exact_flagged_solutions(name, method, case):
    # The sets are in DH angles (theta = q + offset): the same physical posture on every arm.
    r = arm(name)
    theta, flag = CASES[case]
    q = theta - r.dh_theta_offset
    T = hiika.forward_kinematics(r, q)
    res = hiika.solve_ik(r, T, method=method, seed=q)
    assert res.exists.all()
    assert_within_promise(r, res, T)
    # The configuration's own slot carries the flag, and with the seed the representative is it.
    d = np.max(np.abs(wrapped(res.q - q)), axis=1)
    own = int(np.argmin(d))
    assert d[own] < 1e-6, d
    assert res.singular[own] & flag
    # Slots whose branches do not meet at this set stay distinct (q1 + pi across the shoulder
    # bit, q5 + pi across the flip bit; README "Branch slots").
    for s in range(8):
        if flag != SHOULDER:
            assert abs(wrapped(res.q[s, 0] - res.q[s ^ 2, 0])) > np.pi / 2
        if flag != ELBOW:
            assert abs(wrapped(res.q[s, 4] - res.q[s ^ 1, 4])) > np.pi / 2


def test_free_joint_follows_the_seed_at_the_shoulder_singularity(robot):
    q, _ = CASES["q2=pi"]
    T = hiika.forward_kinematics(robot, q)
    for q1 in (0.2, 1.0, 2.0):
        seed = q.copy()
        seed[0] = q1
        res = hiika.solve_ik(robot, T, seed=seed)
        flagged = (res.singular & SHOULDER) > 0
        assert flagged.any()
        assert np.any(np.abs(wrapped(res.q[flagged, 0] - q1)) < 1e-9)
        assert np.nanmax(res.position_error) <= PROMISED_POSITION


def test_free_joint_follows_the_seed_when_the_arm_is_stretched(robot):
    q, _ = CASES["q4=0"]
    T = hiika.forward_kinematics(robot, q)
    seed = q.copy()
    seed[2] = 0.4
    res = hiika.solve_ik(robot, T, seed=seed)
    flagged = (res.singular & ELBOW) > 0
    assert np.any(np.abs(wrapped(res.q[flagged, 2] - 0.4)) < 1e-9)
    assert np.nanmax(res.orientation_error) <= PROMISED_ORIENTATION


def test_merged_elbow_points_fill_both_slots(robot):
    q, _ = CASES["q5=-pi/2"]
    res = hiika.solve_ik(robot, hiika.forward_kinematics(robot, q))
    np.testing.assert_allclose(res.q[:4], res.q[4:], atol=1e-6)
    assert np.all(res.singular & WRIST)
