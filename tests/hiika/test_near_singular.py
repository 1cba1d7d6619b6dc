"""Near singular sets: every branch exact, the branches distinct, the solution set the oracles'.

Near a singular set the pose fixes the joints only to about 1e-10 / sigma_min (conftest
.joint_bound): a joint distance to the configuration that made the pose says nothing there.
What is checked instead:

- every slot is filled and reproduces the pose by the tests' own FK (the promise);
- slots across a structural bit hold different branches: across the shoulder bit q1 differs by
  pi, across the elbow-axis bit q5 differs by pi (README "Branch slots"; tests/hiika/oracles.py
  ``shoulder_flip``, ``elbow_axis_flip``), unless that slot's own configuration is on the
  corresponding singular set, where the two branches meet; the two elbow halves (slots 0-3,
  4-7) hold the two elbow points that an independent line-sphere intersection gives;
- the solution set contains every solution of two independent oracles (our own closed form
  and EAIK, each only where our FK confirms it exact) whose conditioning makes a joint
  distance meaningful, matched one to one.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import hiika
from tests.arms import ALL_ARMS, arm

from . import oracles
from .conftest import (
    PROMISED_ORIENTATION,
    PROMISED_POSITION,
    RECOVERY_CAP,
    assert_within_promise,
    eaik_exact,
    fk_errors,
    joint_bound,
    near_singular,
    wrapped,
)
from .test_ik import perfect_match

SINGLE = ("q4=0", "q2=pi", "q5=-pi/2")
DOUBLE = ("q4=0,q5=-pi/2", "q2=pi,q5=-pi/2", "q2=pi,q4=0")

#: A slot's configuration counts as on the shoulder (elbow) set where |sin theta2| (|sin
#: theta4|) is below this. The two branches across the bit are then one within the promise's
#: resolution: along the self-motion that joins them the pose moves by about d3 |sin theta2|
#: (d5 |sin theta4|), under 1e-10 m only below ~4e-10; 1e-6 leaves the solvers' own
#: singularity tolerance (1e-7 of the link length) a margin of ten.
ON_SET = 1e-6


def elbow_tolerance(robot: hiika.Robot) -> float:
    """How far (m) the elbow point of an exact solution may sit from the oracle's.

    An exact solution reproduces a pose within eps ~ 10 (1e-10 m + reach x 1e-9 rad) of the
    target (the factor for the plane coefficients' lever); the line of possible elbow points
    moves by about eps and its intersection with the sphere |E - O| = d3 by at most
    sqrt(2 d3 eps) (a tangent line; less elsewhere).
    """
    d = oracles.frames(robot, np.zeros((1, 6)))[0]
    d3 = np.linalg.norm(d[2, :3, 3] - d[0, :3, 3])
    reach = d3 + np.linalg.norm(d[4, :3, 3] - d[2, :3, 3]) + np.linalg.norm(
        (robot.T_6_flange @ robot.T_flange_tool)[:3, 3])
    eps = 10 * (PROMISED_POSITION + reach * PROMISED_ORIENTATION)
    return float(np.sqrt(2 * d3 * eps))


def assert_branches_distinct(robot: hiika.Robot, res: hiika.IKResult, T: np.ndarray) -> None:
    """The structural branches of every pose (n, 8 slots) are distinct where they can be."""
    q = res.q
    th = q + robot.dh_theta_offset
    on_shoulder = np.abs(np.sin(th[..., 1])) < ON_SET
    on_elbow = np.abs(np.sin(th[..., 3])) < ON_SET
    for s in range(8):
        dq1 = np.abs(wrapped(q[:, s, 0] - q[:, s ^ 2, 0]))
        bad = np.nonzero((dq1 < np.pi / 2) & ~on_shoulder[:, s])[0]
        assert bad.size == 0, (
            f"slots {s} and {s ^ 2} (shoulder bit) hold one branch at poses {bad[:5]}: "
            f"q1 differs by {dq1[bad[:5]]}, |sin theta2| = {np.abs(np.sin(th[bad[:5], s, 1]))}")
        dq5 = np.abs(wrapped(q[:, s, 4] - q[:, s ^ 1, 4]))
        bad = np.nonzero((dq5 < np.pi / 2) & ~on_elbow[:, s])[0]
        assert bad.size == 0, (
            f"slots {s} and {s ^ 1} (flip bit) hold one branch at poses {bad[:5]}: "
            f"q5 differs by {dq5[bad[:5]]}, |sin theta4| = {np.abs(np.sin(th[bad[:5], s, 3]))}")
    # The elbow halves: slots 0-3 share one elbow point, 4-7 the other, and the two are the
    # oracle's two points (the same point where they merge).
    tol = elbow_tolerance(robot)
    n = q.shape[0]
    E = oracles.elbow_points(robot, q.reshape(-1, 6)).reshape(n, 8, 3)
    Eo, _ = oracles.elbow_line(robot, T)
    for half in (slice(0, 4), slice(4, 8)):
        spread = np.linalg.norm(E[:, half] - E[:, half][:, :1], axis=2).max(axis=1)
        assert spread.max() <= 2 * tol, spread.max()
    d = np.linalg.norm(E[:, [0, 4], None, :] - Eo[:, None, :, :], axis=3)  # (n, half, oracle)
    # Half 0 at one oracle point and half 1 at the other, in either order.
    straight = np.maximum(d[:, 0, 0], d[:, 1, 1])
    crossed = np.maximum(d[:, 0, 1], d[:, 1, 0])
    worst = np.minimum(straight, crossed)
    bad = np.nonzero(~(worst <= tol))[0]
    assert bad.size == 0, f"elbow points off the oracle's at {bad[:5]}: {worst[bad[:5]]} m"


DOUBLE_CASES = [
    *((name, 8, 300, False) for name in ALL_ARMS),
    # Seeds 21 and 22 are the completeness sweep's: 12 + 337 of these poses used to lose slots,
    # exact solutions a hair outside a limit that the clip into the limits spoilt, candidates
    # whose Newton refinement stopped before its (linear, near a singular root) convergence,
    # and slots whose own candidate failed although the partner branch coincides with them.
    ("paper-arm", 21, 2000, False), ("paper-arm", 22, 2000, False),
    # Seeded by the configuration shifted by whole turns (as a planner's previous sample may
    # be): the seed picks the free joint and the 2*pi-equivalents, and the refinement near two
    # sets maps its iterates by it.
    ("paper-arm", 23, 1000, True),
]
DOUBLE_IDS = [f"{c[0]}-{c[1]}-{c[2]}{'-seeded' if c[3] else ''}" for c in DOUBLE_CASES]


@functools.cache
def solved_near_two_sets(name: str, seed: int, n: int, seeded: bool, method: str):
    """Poses within 1e-8..1e-1 rad of two singular sets at once (q2 often exactly at its
    limit, pi) and their IK result: ``(robot, T, result)``."""
    r = arm(name)
    sets = near_singular(r, n, seed=seed)
    q = np.concatenate([sets[k] for k in DOUBLE])
    T = hiika.forward_kinematics(r, q)
    sd = None
    if seeded:
        sd = q + 2 * np.pi * np.random.default_rng(seed).integers(-2, 3, size=q.shape)
    return r, T, hiika.solve_ik(r, T, method=method, seed=sd)


@pytest.fixture(scope="module", autouse=True)
def _forget_solved():
    """The two tests below share each solve (some 50 MB in all); freed after the module."""
    yield
    solved_near_two_sets.cache_clear()


@pytest.mark.parametrize("method", ["hiika", "analytic"])
@pytest.mark.parametrize(("name", "seed", "n", "seeded"), DOUBLE_CASES, ids=DOUBLE_IDS)
def test_near_two_singular_sets_at_once_every_branch_is_exact(name, seed, n, seeded, method):
    r, T, res = solved_near_two_sets(name, seed, n, seeded, method)
    assert res.exists.all(), f"{method}: {np.count_nonzero(~res.exists)} empty slots"
    assert all(x == "" for x in res.reason)
    assert_within_promise(r, res, T)
    # In-limit solutions lie inside the limits themselves, not only within the tolerance band.
    inside = (res.q >= r.q_min) & (res.q <= r.q_max)
    assert inside.all(axis=2)[res.within_limits].all()


@pytest.mark.parametrize("method", ["hiika", "analytic"])
@pytest.mark.parametrize(("name", "seed", "n", "seeded"), DOUBLE_CASES, ids=DOUBLE_IDS)
def test_near_two_singular_sets_at_once_the_branches_are_distinct(name, seed, n, seeded, method):
    r, T, res = solved_near_two_sets(name, seed, n, seeded, method)
    assert res.exists.all()
    assert_branches_distinct(r, res, T)


@pytest.mark.parametrize("method", ["hiika", "analytic"])
def test_near_one_singular_set_the_branches_are_distinct(any_arm, method):
    sets = near_singular(any_arm, 200, seed=31)
    q = np.concatenate([sets[k] for k in SINGLE])
    T = hiika.forward_kinematics(any_arm, q)
    res = hiika.solve_ik(any_arm, T, method=method)
    assert res.exists.all()
    assert_within_promise(any_arm, res, T)
    assert_branches_distinct(any_arm, res, T)


@pytest.fixture(scope="module")
def oracle_sets(any_arm):
    """Poses near each singular set (single and double) and the oracles' exact solutions.

    Returns ``(T (n, 4, 4), [(Q (k, 6), bound (k,))] per pose and oracle, counts)``: our
    closed form's and EAIK's solutions that our FK confirms within the promise, with their
    joint bounds; only those whose bound is under the cap are kept (elsewhere a joint
    distance says nothing).
    """
    sets = near_singular(any_arm, 60, seed=17)
    q = np.concatenate(list(sets.values()))
    T = hiika.forward_kinematics(any_arm, q)
    n = T.shape[0]
    Qc = oracles.closed_form(any_arm, T)  # (n, 8, 6), NaN where a subproblem failed
    filled = np.isfinite(Qc).all(axis=2)
    Qc0 = np.where(filled[..., None], Qc, 0.0)
    dp, dr = fk_errors(any_arm, Qc0, T[:, None])
    exact_c = filled & (dp <= PROMISED_POSITION) & (dr <= PROMISED_ORIENTATION)
    bound_c = joint_bound(any_arm, Qc0.reshape(-1, 6)).reshape(n, 8)
    bot = oracles.eaik_solver(any_arm)
    out, counts = [], {"closed form": int(exact_c.sum()), "eaik": 0, "kept": 0}
    for i in range(n):
        keep = exact_c[i] & (bound_c[i] <= RECOVERY_CAP)
        per = [(Qc[i][keep], bound_c[i][keep])]
        Qe, _ = eaik_exact(any_arm, bot, T[i])
        counts["eaik"] += Qe.shape[0]
        be = joint_bound(any_arm, Qe) if Qe.shape[0] else np.zeros(0)
        per.append((Qe[be <= RECOVERY_CAP], be[be <= RECOVERY_CAP]))
        counts["kept"] += sum(x[0].shape[0] for x in per)
        out.append(per)
    return T, out, counts


@pytest.mark.parametrize("method", ["hiika", "analytic"])
def test_solution_set_contains_every_exact_oracle_solution_near_singular_sets(
    any_arm, oracle_sets, method
):
    T, per_pose, counts = oracle_sets
    # Not vacuous: most oracle solutions are exact, and many are conditioned well enough.
    n = T.shape[0]
    assert counts["closed form"] > 0.6 * 8 * n and counts["eaik"] > 0.4 * 8 * n, counts
    assert counts["kept"] > 0.5 * 8 * n, counts
    res = hiika.solve_ik(any_arm, T, method=method)
    assert res.exists.all()
    for i, per in enumerate(per_pose):
        for which, (Q, bound) in zip(("closed form", "eaik"), per, strict=True):
            d = np.max(np.abs(wrapped(Q[:, None, :] - res.q[i][None, :, :])), axis=2)
            assert perfect_match(d <= bound[:, None]), (
                f"{method} pose {i}: an exact {which} solution is missing or two share a "
                f"slot; distances {d.min(axis=1)}, bounds {bound}")


#: Poses near two singular sets at once where hiika's method returned a wrong branch or left
#: slots empty (found by the branch checks above over 18,000 near-singular poses per arm,
#: near_singular seeds 8 and 40-45, and the seeded case): (arm, configuration that makes the
#: pose [rad], whether it is also the seed).
HARD = {
    # theta4 = -2.2e-5, theta5 = -pi/2 - 1.2e-5: slot 4 held a second copy of the flip-1 branch
    # (q3 0.36, q5 +1.57) instead of the flip-0 branch (q3 -2.78, q5 -1.57).
    "long-wide-q4~2e-5-q5~-pi/2": ("long-wide", [
        1.911019804923547, 3.10931832230305, 0.36025485269030944, -2.1677372297224095e-05,
        -1.5708083195414764, -6.348692129254135], False),
    # theta2 = pi - 1.35e-6, theta4 = 1.4e-8: slot 2 held slot 0's shoulder branch again
    # (q1 -2.45) instead of the shoulder flip (q1 0.69).
    "ceiling-short-q2~pi-1e-6-q4~1e-8": ("ceiling-short", [
        0.68968847207145, 3.3079476688232874, 0.673708506708695, 0.45215346249642335,
        0.5484098021153905, -0.019111457803369092], False),
    # theta2 = pi - 5.8e-5, theta4 = -3.7e-8: slots 1 and 5 empty ("2 of 8 branches not
    # resolved"), where the closed form and the analytic method find all 8 exactly.
    "ceiling-short-q2~pi-6e-5-q4~4e-8": ("ceiling-short", [
        1.6314589357201983, 3.3078893558226627, 1.5147570478447374, 0.4521534117721139,
        -3.4668631783461232, -1.893210054451613], False),
    # The paper arm, seeded by the very configuration (theta4 = 2.3e-5, theta5 = -pi/2 + 2e-6):
    # slots 2 and 3 both hold (q3 1.156, q5 -1.571); the flip of slot 2 (q3 -1.986, q5 +1.571)
    # is lost. Unseeded, all 8 are there.
    "paper-arm-seeded-q4~2e-5-q5~-pi/2": ("paper-arm", [
        1.2277762480877406, 3.127219004413444, 1.155923643965204, 2.336148366293192e-05,
        -1.5707984558105084, -2.076441504671366], True),
    # Found by the same sweep on the restructured modules (near_singular seeds 8 and 40-45):
    # theta2 = pi, theta5 = -pi/2 - 5e-6: slot 4 repeated slot 6's shoulder branch (the elbow
    # partners of a root on axis 1 and of its shoulder partner took one shoulder column).
    "ceiling-short-q2=pi-q5~-pi/2-5e-6": ("ceiling-short", [
        2.901872181510244, 3.307949011860495, -0.43377597367464166, -1.8021666330630959,
        -2.202360497637242, -1.3101650199740542], False),
    # theta2 = pi, theta5 = -pi/2 - 3.3e-5: slots 2 and 3 empty.
    "ceiling-short-q2=pi-q5~-pi/2-3e-5": ("ceiling-short", [
        2.4529090131367735, 3.307949011860495, 0.44745587958974875, 2.712377071207995,
        -2.2023882634714873, -1.7712661216971586], False),
    # theta2 = pi - 8.8e-4, theta4 = -1.3e-7: slots 0 and 1 refined onto one branch.
    "ceiling-short-q2~pi-9e-4-q4~-1e-7": ("ceiling-short", [
        2.72232143988586, 3.307073288769582, 2.0899066585670125, 0.4521533220835753,
        0.8124437215113884, -1.9804522868490897], False),
    "offset-base-tool-q2=pi-q4~-1e-7": ("offset-base-tool", [
        -2.376199438771196, 4.024876351396509, -0.046907649435518506, -0.5735178794129884,
        2.692210065270678, -4.3180644896998235], False),
    # Seeded by the configuration: theta4 = 1.6e-5, theta5 = -pi/2 - 1.2e-5 (a stretched start
    # took the slot of an exact elbow partner), and theta4 = -4.7e-6, theta5 = -pi/2 - 4.4e-6.
    "long-wide-seeded-q4~2e-5-q5~-pi/2": ("long-wide", [
        3.2892851558234195, 3.1288524171193837, 0.9344083953292227, 1.555277916058773e-05,
        -1.570808369746135, -6.136711810024737], True),
    "ceiling-short-seeded-q4~-5e-6-q5~-pi/2": ("ceiling-short", [
        1.2731151864060801, 3.2067688749077368, -0.01123215110360476, 0.45214874891726525,
        -2.2023597680430367, -0.3673869729950596], True),
}


@pytest.mark.parametrize("method", ["hiika", "analytic"])
@pytest.mark.parametrize("case", list(HARD))
def test_hard_poses_near_two_singular_sets_keep_every_branch(case, method):
    name, q, seeded = HARD[case]
    r = arm(name)
    T = hiika.forward_kinematics(r, np.array([q]))
    res = hiika.solve_ik(r, T, method=method, seed=np.array([q]) if seeded else None)
    assert res.exists.all(), f"{method}: slots {np.nonzero(~res.exists[0])[0]} empty"
    assert_within_promise(r, res, T)
    assert_branches_distinct(r, res, T)

