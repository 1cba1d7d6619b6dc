"""The IK seed: checked (finite, within +-1e3 rad) and never deciding what is within the limits.

The seed picks, for each solution, which 2*pi-equivalent is returned (the one within the limits
nearest the seed) and, at a singular pose, the free joint; nothing else. Checked on every arm of
``tests.arms.ALL_ARMS`` against references of the tests' own: FK (the promise), the unseeded
solution set, and the within-limits test and nearest equivalent computed here by enumerating
whole turns. Poses whose branches a joint distance cannot tell apart (conftest.resolvable) and
singular slots, where the seed legitimately moves the free joint, are left to
tests/hiika/test_near_singular.py, as test_ik does.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import hiika
from tests.arms import ALL_ARMS, arm

from .conftest import assert_within_promise, recovery_tol, resolvable, wrapped

#: hiika's documented seed bound [rad] (the bound of a robot model's joint limits), pinned as a
#: literal: a bound moved inside hiika must turn these tests red.
SEED_BOUND = 1e3
#: Tolerance of a joint on its limit [rad], as the README states for ``within_limits``.
LIMIT_TOL = 1e-9
EXACT = ("hiika", "analytic")
ROOT = Path(__file__).resolve().parents[2]

#: Seeds the solver must accept: in the limits, turns beyond them, the bound itself.
ACCEPTED = {
    "in-limits": lambda rng, r, n: rng.uniform(r.q_min, r.q_max, size=(n, 6)),
    "three-turns-out": lambda rng, r, n: rng.uniform(r.q_min - 6 * np.pi, r.q_max + 6 * np.pi,
                                                     size=(n, 6)),
    "uniform-bound": lambda rng, r, n: rng.uniform(-SEED_BOUND, SEED_BOUND, size=(n, 6)),
    "at-bound": lambda rng, r, n: SEED_BOUND * rng.choice([-1.0, 1.0], size=(n, 6)),
}
#: Values the solver must refuse in any joint of a seed.
REFUSED = (1e300, -1e300, 1e308, 1e10, 1e6, -1e6, SEED_BOUND * (1 + 1e-12), np.nan, np.inf,
           -np.inf)


def turns(q: np.ndarray, k: int = 200) -> np.ndarray:
    """The 2*pi-equivalents q + 2*pi*m, m = -k..k, of angles q (...), shape (2k+1, ...)."""
    m = np.arange(-k, k + 1).reshape(-1, *([1] * q.ndim))
    return q[None] + 2 * np.pi * m


def in_limit_equivalents(robot: hiika.Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For joint vectors q (..., 6): each joint's 2*pi-equivalents (2k+1, ..., 6) and which of
    them lie within the limits (with the README's tolerance)."""
    cand = turns(q, 4 + int(np.ceil(np.max(robot.q_max - robot.q_min) / (2 * np.pi))))
    inside = (cand >= robot.q_min - LIMIT_TOL) & (cand <= robot.q_max + LIMIT_TOL)
    return cand, inside


def reference_within(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """Whether some 2*pi-equivalent of every joint of q (..., 6) lies within the limits."""
    _, inside = in_limit_equivalents(robot, q)
    return inside.any(axis=0).all(axis=-1)


def square_waypoint0() -> np.ndarray:
    """The tool pose of waypoint 0 of examples/square.json, (4, 4) [m]."""
    wp = json.loads((ROOT / "examples" / "square.json").read_text())["waypoints"][0]
    o, p = wp["orientation"], wp["position"]
    quat = np.array([[o[k]] for k in "wxyz"])
    w, x, y, z = quat / np.linalg.norm(quat)  # the request's 10 digits, made unit as the API does
    T = np.eye(4)
    T[:3, :3] = hiika.quaternions_to_matrices(w, x, y, z)[0]
    T[:3, 3] = [p["x"], p["y"], p["z"]]
    return T


@pytest.mark.parametrize("method", hiika.METHODS)
@pytest.mark.parametrize("value", REFUSED)
def test_a_seed_joint_not_finite_or_beyond_the_bound_is_refused(robot, method, value):
    T = hiika.forward_kinematics(robot, 0.5 * (robot.q_min + robot.q_max))
    for j in range(6):
        seed = np.zeros(6)
        seed[j] = value
        with pytest.raises(hiika.InvalidJoints, match=f"seed joint {j + 1} ") as err:
            hiika.solve_ik(robot, T, method=method, seed=seed)
        assert err.value.index is None
        # One seed per pose: the error names the pose (row) as well as the joint.
        seeds = np.zeros((3, 6))
        seeds[2, j] = value
        with pytest.raises(hiika.InvalidJoints, match=f"seed joint {j + 1} ") as err:
            hiika.solve_ik(robot, np.stack([T] * 3), method=method, seed=seeds)
        assert err.value.index == 2
        assert "joint vector 2" in str(err.value)


def test_the_issue_seeds_are_refused_and_the_bound_itself_is_not(robot):
    T = square_waypoint0()
    with pytest.raises(hiika.InvalidJoints, match="seed joint 4 is 1e\\+308"):
        hiika.solve_ik(robot, T, seed=[1.5, 1.5, 1.5, 1e308, -1.5, -1.5])
    with pytest.raises(hiika.InvalidJoints, match="seed joint 1 is 1e\\+10"):
        hiika.solve_ik(robot, T, seed=[1e10, 0.0, 0.0, 0.0, 0.0, 0.0])
    base = hiika.solve_ik(robot, T)
    assert base.exists.all()
    np.testing.assert_array_equal(base.within_limits, reference_within(robot, base.q))
    for q4 in (SEED_BOUND, -SEED_BOUND, 1.5):
        res = hiika.solve_ik(robot, T, seed=[1.5, 1.5, 1.5, q4, -1.5, -1.5])
        assert res.exists.all()
        assert_within_promise(robot, res, T)
        np.testing.assert_array_equal(res.within_limits, base.within_limits)
        np.testing.assert_array_equal(res.within_limits, reference_within(robot, res.q))
    for q1 in (SEED_BOUND, -SEED_BOUND):
        res = hiika.solve_ik(robot, T, seed=[q1, 0.0, 0.0, 0.0, 0.0, 0.0])
        assert res.exists.all() and res.reason == ""
        np.testing.assert_array_equal(res.within_limits, base.within_limits)


@pytest.fixture(scope="module", params=ALL_ARMS)
def arm_poses(request):
    """An arm, 150 seeded random configurations in its limits, their poses, unseeded IK."""
    robot = arm(request.param)
    rng = np.random.default_rng(1212 + ALL_ARMS.index(request.param))
    q = rng.uniform(robot.q_min, robot.q_max, size=(150, 6))
    T = hiika.forward_kinematics(robot, q)
    return robot, q, T, {m: hiika.solve_ik(robot, T, method=m) for m in EXACT}


@pytest.mark.parametrize("method", EXACT)
@pytest.mark.parametrize("kind", list(ACCEPTED))
def test_the_seed_changes_only_the_choice_among_2pi_equivalents(arm_poses, method, kind):
    robot, q, T, unseeded = arm_poses
    base = unseeded[method]
    seed = ACCEPTED[kind](np.random.default_rng(ALL_ARMS.index(robot.name)), robot, q.shape[0])
    res = hiika.solve_ik(robot, T, method=method, seed=seed)
    assert_within_promise(robot, res, T)
    # Compared where the branches are distinct and none is singular (the free joint's value).
    ok = resolvable(robot, q) & ~(base.singular != 0).any(axis=1) & ~(res.singular != 0).any(
        axis=1)
    assert ok.mean() > 0.9
    assert base.exists[ok].all() and res.exists[ok].all()
    # The same solutions modulo 2*pi, slot by slot.
    d = np.max(np.abs(wrapped(res.q[ok] - base.q[ok])), axis=2)
    tol = recovery_tol(robot, base.q[ok].reshape(-1, 6)).reshape(d.shape)
    assert np.all(d <= tol), np.max(d - tol)
    # Within the limits exactly where some 2*pi-equivalent is, with or without the seed.
    np.testing.assert_array_equal(res.within_limits[ok], base.within_limits[ok])
    np.testing.assert_array_equal(res.within_limits, reference_within(robot, res.q))
    assert res.within_limits[ok].any() and not res.within_limits[ok].all()
    # Each joint with an in-limit equivalent is the in-limit equivalent nearest the seed (the
    # seed as given, not reduced), every joint of a slot within the limits among them.
    cand, inside = in_limit_equivalents(robot, res.q)
    has = inside.any(axis=0) & res.exists[..., None]
    s = np.broadcast_to(seed[:, None, :], res.q.shape)
    nearest = np.where(inside, np.abs(cand - s[None]), np.inf).min(axis=0)
    got = np.abs(res.q - s)
    lo_ok = res.q >= robot.q_min - LIMIT_TOL
    hi_ok = res.q <= robot.q_max + LIMIT_TOL
    assert np.all((lo_ok & hi_ok)[has])
    assert np.all(got[has] <= nearest[has] + 1e-9), np.max((got - nearest)[has])
    assert has[res.within_limits].all()


@pytest.mark.parametrize("method", EXACT)
def test_the_free_joint_at_full_stretch_keeps_the_seed_angle(robot, method):
    # Wrist stretched (theta4 = 0): q3 is free and follows the seed. Its value is the seed's
    # angle (modulo 2*pi), the in-limit equivalent nearest the seed where there is one; the
    # reduction of a far seed must not move it.
    rng = np.random.default_rng(4)
    q = rng.uniform(robot.q_min, robot.q_max, size=(20, 6))
    q[:, 3] = -robot.dh_theta_offset[3]
    T = hiika.forward_kinematics(robot, q)
    for s3 in (0.3, robot.q_max[2] + 5.0, robot.q_min[2] - 5.0, SEED_BOUND, -SEED_BOUND, 123.4):
        seed = q.copy()
        seed[:, 2] = s3
        res = hiika.solve_ik(robot, T, method=method, seed=seed)
        assert_within_promise(robot, res, T)
        free = res.exists & ((res.singular & hiika.WRIST) > 0)
        assert free.mean() > 0.9
        q3 = res.q[..., 2][free]
        assert np.all(np.abs(wrapped(q3 - s3)) <= 1e-9)
        cand = turns(np.array(s3), 200)
        inside = cand[(cand >= robot.q_min[2] - LIMIT_TOL) & (cand <= robot.q_max[2] + LIMIT_TOL)]
        if inside.size:
            np.testing.assert_allclose(q3, inside[np.argmin(np.abs(inside - s3))], atol=1e-9)
        np.testing.assert_array_equal(res.within_limits, reference_within(robot, res.q))
