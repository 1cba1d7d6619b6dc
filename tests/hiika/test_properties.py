"""Property tests over generated joint vectors, arms and batch shapes (hypothesis, fixed seed)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, seed, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import hiika
from tests.arms import ALL_ARMS, arm

from .conftest import assert_within_promise, recovery_tol, resolvable, wrapped

ARMS = {name: arm(name) for name in ALL_ARMS}
unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)


def configurations(name: str, n: int):
    """(arm name, joint vectors inside that arm's limits, shape (n, 6))."""
    r = ARMS[name]
    return arrays(np.float64, (n, 6), elements=unit).map(
        lambda u: (name, r.q_min + u * (r.q_max - r.q_min))
    )


arm_and_batch = st.tuples(st.sampled_from(ALL_ARMS), st.integers(min_value=1, max_value=6)).flatmap(
    lambda a: configurations(*a)
)


@seed(20261212)
@settings(max_examples=60, deadline=None)
@given(arm_and_batch)
def test_every_configuration_is_recovered_exactly_in_any_batch(case):
    name, q = case
    r = ARMS[name]
    T = hiika.forward_kinematics(r, q)
    res = hiika.solve_ik(r, T)
    assert res.q.shape == (q.shape[0], 8, 6)
    assert_within_promise(r, res, T)
    ok, tol = resolvable(r, q), recovery_tol(r, q)
    for i in range(q.shape[0]):
        d = np.abs(wrapped(res.q[i] - q[i])).max(axis=1)
        # recovered up to the conditioning of the pose (capped; beyond it see test_near_singular)
        assert not ok[i] or np.nanmin(d) <= tol[i]
        one = hiika.solve_ik(r, T[i])
        np.testing.assert_allclose(one.q, res.q[i], atol=1e-12, equal_nan=True)


@seed(7)
@settings(max_examples=30, deadline=None)
@given(st.sampled_from(ALL_ARMS).flatmap(lambda name: configurations(name, 1)))
def test_fk_of_every_returned_solution_is_the_target(case):
    name, q = case
    r = ARMS[name]
    T = hiika.forward_kinematics(r, q[0])
    for method in ("hiika", "analytic"):
        res = hiika.solve_ik(r, T, method=method)
        assert res.n_solutions == 8
        assert_within_promise(r, res, T)
