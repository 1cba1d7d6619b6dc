"""Fixtures of the kinematics tests: the arms, seeded random configurations, EAIK, the promise.

The accuracy promise is pinned here as literals from the README, not imported from hiika: a
bound loosened inside hiika must turn tests red, not move them along with it.
"""

from __future__ import annotations

import numpy as np
import pytest

import hiika
from tests.arms import ALL_ARMS, arm

from . import oracles

#: README: every solution reproduces the pose "to 1e-10 m and 1e-9 rad by forward kinematics".
PROMISED_POSITION = 1e-10  # m, README
PROMISED_ORIENTATION = 1e-9  # rad, README

#: Largest joint-space tolerance [rad] a recovery or set comparison may use. Generic branches of
#: one pose lie O(1) rad apart (the flips differ by pi in two joints); 1e-3 rad still tells any
#: of them apart. Where the conditioning bound (:func:`joint_bound`) exceeds it, a joint
#: distance says nothing and those poses are compared as solution sets instead.
RECOVERY_CAP = 1e-3  # rad

N_RANDOM = 2000


def wrapped(d: np.ndarray) -> np.ndarray:
    """Angle differences wrapped to [-pi, pi)."""
    return oracles.wrapped(d)


def fk_errors(robot: hiika.Robot, q: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FK error of joint vectors q (..., 6) against poses T (..., 4, 4), by the tests' own FK."""
    shape = q.shape[:-1]
    Tq = oracles.fk(robot, q.reshape(-1, 6)).reshape(*shape, 4, 4)
    dp, dr = hiika.pose_errors(Tq, np.broadcast_to(T, (*shape, 4, 4)))
    return dp, dr


def assert_within_promise(robot: hiika.Robot, res: hiika.IKResult, T: np.ndarray) -> None:
    """Every existing slot of ``res`` reproduces its pose by the tests' own FK, and the reported
    errors are those errors (and meet the promise themselves)."""
    q = res.q[res.exists]
    Tt = np.broadcast_to(T[..., None, :, :], (*res.exists.shape, 4, 4))[res.exists]
    dp, dr = hiika.pose_errors(oracles.fk(robot, q), Tt)
    assert dp.max(initial=0.0) <= PROMISED_POSITION, dp.max()
    assert dr.max(initial=0.0) <= PROMISED_ORIENTATION, dr.max()
    assert np.nanmax(res.position_error, initial=0.0) <= PROMISED_POSITION
    assert np.nanmax(res.orientation_error, initial=0.0) <= PROMISED_ORIENTATION
    np.testing.assert_allclose(res.position_error[res.exists], dp, atol=1e-14)
    np.testing.assert_allclose(res.orientation_error[res.exists], dr, atol=1e-14)


def eaik_exact(robot: hiika.Robot, bot, T: np.ndarray) -> tuple[np.ndarray, int]:
    """EAIK's solutions of the world pose T (4, 4) that our FK confirms within the promise.

    Returns ``(q (k, 6), n_returned)``. EAIK is wrong near some singular sets (ik-notes: at
    q2 = pi it returns solutions up to 0.84 m off, flagged least-squares or not); those are
    dropped here, and the count says how many it gave.
    """
    sol = bot.IK(np.linalg.inv(robot.T_world_base) @ T)  # EAIK solves for T_base_tool
    Q = np.asarray(sol.Q, dtype=float).reshape(-1, 6)
    if Q.shape[0] == 0:
        return Q, 0
    dp, dr = hiika.pose_errors(oracles.fk(robot, Q), T[None])
    return Q[(dp <= PROMISED_POSITION) & (dr <= PROMISED_ORIENTATION)], Q.shape[0]


def joint_bound(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """How far (rad) an exact solution may sit from another exact one of the same branch, (n,).

    A solution meeting the promise has a pose error e with |e| <= hypot(1e-10 m, 1e-9 rad); to
    first order it moves the joints by at most |e| / sigma_min(J) (the smallest singular value
    of the Jacobian at q). Near a singular set sigma_min -> 0 (on the paper arm sigma_min ~
    q4^2 near full stretch: ~1e-18 at q4 = 1e-8) and the bound becomes meaningless.
    """
    e = np.hypot(PROMISED_POSITION, PROMISED_ORIENTATION)
    return 1e-9 + e / np.maximum(oracles.sigma_min(robot, q), 1e-300)


def recovery_tol(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """The joint tolerance (rad) of a recovery check at q (n, 6): the bound, capped, (n,)."""
    return np.minimum(joint_bound(robot, q), RECOVERY_CAP)


def resolvable(robot: hiika.Robot, q: np.ndarray) -> np.ndarray:
    """Where a joint distance means something, (n,): the conditioning bound is under the cap."""
    return joint_bound(robot, q) <= RECOVERY_CAP


def near_singular(robot: hiika.Robot, n: int, seed: int) -> dict[str, np.ndarray]:
    """Joint vectors drawn close to each singular set, (n, 6) per set [rad].

    The sets are in DH angles (theta = q + offset): theta2 = pi, theta4 = 0, theta5 = -pi/2
    (det J = -d3^2 d5 sin theta2 sin^2 theta4 cos theta5 for this axis layout). Offsets
    1e-8..1e-1 rad either side, clipped into the limits (q2 = pi is a limit of the paper arm,
    so about half of those poses are exactly on it).
    """
    rng = np.random.default_rng(seed)
    out = {}
    off = robot.dh_theta_offset
    sets = {
        "q4=0": ((3, 0.0),),
        "q2=pi": ((1, np.pi),),
        "q5=-pi/2": ((4, -np.pi / 2),),
        # Two singular sets at once: the hardest poses for any 1-D search.
        "q4=0,q5=-pi/2": ((3, 0.0), (4, -np.pi / 2)),
        "q2=pi,q5=-pi/2": ((1, np.pi), (4, -np.pi / 2)),
        "q2=pi,q4=0": ((1, np.pi), (3, 0.0)),
    }
    for name, pins in sets.items():
        q = rng.uniform(robot.q_min, robot.q_max, size=(n, 6))
        for joint, value in pins:
            offsets = 10.0 ** rng.uniform(-8, -1, size=n) * rng.choice([-1, 1], size=n)
            q[:, joint] = np.clip(value - off[joint] + offsets, robot.q_min[joint],
                                  robot.q_max[joint])
        out[name] = q
    return out


@pytest.fixture(scope="session")
def robot() -> hiika.Robot:
    """The paper's arm."""
    return hiika.load_robot("paper-arm")


@pytest.fixture(scope="session")
def random_q(robot: hiika.Robot) -> np.ndarray:
    """2,000 seeded joint vectors inside the paper arm's limits, (2000, 6) [rad]."""
    rng = np.random.default_rng(20261212)
    return rng.uniform(robot.q_min, robot.q_max, size=(N_RANDOM, 6))


@pytest.fixture(scope="session", params=ALL_ARMS)
def any_arm(request: pytest.FixtureRequest) -> hiika.Robot:
    """Each arm of the tests: the paper arm as shipped and the seeded arms of tests/arms.py."""
    return arm(request.param)


@pytest.fixture(scope="session")
def arm_q(any_arm: hiika.Robot) -> np.ndarray:
    """1,000 seeded joint vectors inside that arm's limits, (1000, 6) [rad]."""
    rng = np.random.default_rng(20261213 + ALL_ARMS.index(any_arm.name))
    return rng.uniform(any_arm.q_min, any_arm.q_max, size=(1000, 6))
