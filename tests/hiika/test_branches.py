"""Branch slots (README "Branch slots"): slot 4 e + 2 s + f means one arm configuration.

- e: which of the two elbow points, s: the shoulder flip (theta1 + pi, -theta2, theta3 + pi),
  f: the elbow-axis flip (theta3 + pi, -theta4, theta5 + pi), in DH angles theta = q + offset.
- On generic poses every slot equals the same slot of our own closed form
  (tests/hiika/oracles.py), which orders its solutions by the documented sign conventions;
  slots across the s and f bits are those flips of each other; nothing is flagged singular.
- Along a smooth path each slot moves smoothly (a planner may follow one).
"""

from __future__ import annotations

import numpy as np
import pytest

import hiika

from . import oracles
from .conftest import recovery_tol, resolvable, wrapped

EXACT = ("hiika", "analytic")


@pytest.fixture(scope="module")
def generic(any_arm, arm_q):
    """The resolvable random configurations of the arm, their poses and the closed form's slots."""
    q = arm_q[resolvable(any_arm, arm_q)][:600]
    T = hiika.forward_kinematics(any_arm, q)
    return q, T, oracles.closed_form(any_arm, T)


@pytest.mark.parametrize("method", EXACT)
def test_every_slot_is_the_same_slot_of_an_independent_closed_form(any_arm, generic, method):
    q, T, X = generic
    res = hiika.solve_ik(any_arm, T, method=method)
    assert np.isfinite(X).all()
    d = np.max(np.abs(wrapped(res.q - X)), axis=2)  # (n, 8)
    tol = recovery_tol(any_arm, X.reshape(-1, 6)).reshape(d.shape)
    bad = np.argwhere(~(d <= tol))
    assert bad.size == 0, f"{method}: (pose, slot) {bad[:5].tolist()}: {d[tuple(bad[:5].T)]}"


@pytest.mark.parametrize("method", EXACT)
def test_slots_across_the_shoulder_and_flip_bits_are_those_flips(any_arm, generic, method):
    q, T, _ = generic
    res = hiika.solve_ik(any_arm, T, method=method)
    for s in range(8):
        tol = recovery_tol(any_arm, res.q[:, s ^ 2])
        d = np.abs(wrapped(oracles.shoulder_flip(any_arm, res.q[:, s]) - res.q[:, s ^ 2]))
        assert np.all(d.max(axis=1) <= tol), (s, d.max())
        tol = recovery_tol(any_arm, res.q[:, s ^ 1])
        d = np.abs(wrapped(oracles.elbow_axis_flip(any_arm, res.q[:, s]) - res.q[:, s ^ 1]))
        assert np.all(d.max(axis=1) <= tol), (s, d.max())
    # Generic poses are not flagged singular.
    assert (res.singular == 0).all()
    assert [hiika.slot_name(s) for s in (0, 5, 6)] == [
        "elbow0-shoulder0-flip0", "elbow1-shoulder0-flip1", "elbow1-shoulder1-flip0"]


def theta_path(robot: hiika.Robot, n: int = 200) -> np.ndarray:
    """A smooth joint path (n, 6) [rad] far from every singular set, in DH angles of the arm."""
    s = np.linspace(0, 1, n)[:, None]
    theta = np.array([0.5, 2.2, 0.8, 0.7, -1.0, -1.2]) + s * np.array(
        [0.6, 0.4, 0.9, 0.5, 0.8, 0.6])
    return theta - robot.dh_theta_offset


@pytest.mark.parametrize("method", EXACT)
def test_slots_keep_their_identity_along_a_smooth_path(any_arm, method):
    # theta2 in [2.2, 2.6], theta4 in [0.7, 1.2], theta5 in [-1.0, -0.2]: away from every set.
    q = theta_path(any_arm)
    T = hiika.forward_kinematics(any_arm, q)
    res = hiika.solve_ik(any_arm, T, method=method)
    step = np.abs(wrapped(np.diff(res.q, axis=0))).max(axis=(0, 2))
    assert np.all(step < 0.1), step
    # and the path's own configuration stays in one slot
    own = np.argmin(np.abs(wrapped(res.q - q[:, None])).max(axis=2), axis=1)
    assert np.all(own == own[0])
    # Seeded from the previous sample, as a planner would: the same slots.
    seeded = hiika.solve_ik(any_arm, T[1:], method=method, seed=res.q[:-1, own[0]])
    np.testing.assert_allclose(wrapped(seeded.q - res.q[1:]), 0.0, atol=1e-9)
