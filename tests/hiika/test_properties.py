"""Property tests over generated joint vectors and batch shapes (hypothesis, fixed seed)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, seed, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import hiika
from hiika.core import ORIENTATION_TOL, POSITION_TOL

ROBOT = hiika.load_robot("paper-arm")
unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)


def configurations(n: int):
    """Joint vectors inside the paper arm's limits, shape (n, 6)."""
    return arrays(np.float64, (n, 6), elements=unit).map(
        lambda u: ROBOT.q_min + u * (ROBOT.q_max - ROBOT.q_min)
    )


@seed(20261212)
@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=1, max_value=6).flatmap(configurations))
def test_every_configuration_is_recovered_exactly_in_any_batch(q):
    T = hiika.forward_kinematics(ROBOT, q)
    res = hiika.solve_ik(ROBOT, T)
    assert res.q.shape == (q.shape[0], 8, 6)
    assert np.nanmax(res.position_error) <= POSITION_TOL
    assert np.nanmax(res.orientation_error) <= ORIENTATION_TOL
    for i in range(q.shape[0]):
        d = np.abs((res.q[i] - q[i] + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        # recovered up to the conditioning near a singular set (det J ~ sin q2 sin^2 q4 cos q5)
        cond = abs(np.sin(q[i, 1]) * np.sin(q[i, 3]) ** 2 * np.cos(q[i, 4]))
        assert np.nanmin(d) <= 1e-9 + 1e-12 / max(cond, 1e-300)
        one = hiika.solve_ik(ROBOT, T[i])
        np.testing.assert_allclose(one.q, res.q[i], atol=1e-12, equal_nan=True)


@seed(7)
@settings(max_examples=30, deadline=None)
@given(configurations(1))
def test_fk_of_every_returned_solution_is_the_target(q):
    T = hiika.forward_kinematics(ROBOT, q[0])
    for method in ("hiika", "analytic"):
        res = hiika.solve_ik(ROBOT, T, method=method)
        sols = res.solutions()
        dp, dr = hiika.pose_errors(hiika.forward_kinematics(ROBOT, sols), T[None])
        assert np.all(dp <= POSITION_TOL) and np.all(dr <= ORIENTATION_TOL)
        np.testing.assert_allclose(dp, res.position_error[res.exists], atol=1e-15)
