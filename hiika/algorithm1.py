"""Algorithm 1 of the paper as printed: a fixed-step scan of joint 1 around each estimate.

For each of the two level-1 estimates, q1 steps by alpha away from the estimate up to +sigma; at
each step joints 2-6 follow analytically (two q2 branches, eq. (3), and two q4 branches, eq. (5));
the first step at which a solution's FK errors are within epsilon (position) and gamma
(orientation) is accepted, and its accepted solutions are returned. If the upward scan finds
nothing, the downward scan to -sigma runs (the printed condition "if Res(j) is not empty" before
the downward loop can only mean "is empty": a found result has already been returned).

This is the faithful reproduction, kept to compare against: it returns approximate solutions with
errors up to gamma (0.5-1 deg with Table 4's parameters), and may miss solutions far from the
estimates.
"""

from __future__ import annotations

import numpy as np

from .assembly import assemble
from .completion import Candidates, complete
from .kinematics import forward_kinematics, pose_errors
from .level1 import estimate_q1
from .level2 import branches, coefficients
from .result import IKResult
from .robot import Robot
from .slots import slot_signs
from .targets import Targets, reach_reasons

#: Most (pose, step) pairs of the scan evaluated between two deadline checks.
SCAN_CANDIDATES = 20_000


def solve_paper(
    robot: Robot,
    tg: Targets,
    *,
    seed: np.ndarray | None,
    singular_tol: float,
    delta: float = 1e-7,
    tau: int = 5,
    sigma: float = np.deg2rad(5.0),
    epsilon: float = 1e-5,
    gamma: float = np.deg2rad(1.0),
    alpha: float = np.deg2rad(0.001),
    chunk: int = 200,
    deadline: float | None = None,
) -> IKResult:
    """IK of a batch by Algorithm 1 with Table 4's parameters as defaults (SI units).

    ``deadline`` (an absolute ``time.monotonic()``, or None) is checked between the chunks of
    the scan (``chunk`` steps of every pending pose), not before the first.

    Raises:
        DeadlinePassed: the deadline passed.
    """
    from .solve import check_deadline  # solve imports this module
    n = tg.w.shape[0]
    est = estimate_q1(robot, tg, delta=delta, tau=tau)
    if seed is not None:
        est = np.concatenate([seed[:, :1], est], axis=1)
    cf = coefficients(robot, tg)
    steps = int(round(sigma / alpha))
    T6_inv = np.linalg.inv(robot.T_6_tool)
    T_goal6 = tg.T_world_tool @ T6_inv
    found_q: list[np.ndarray] = []
    found_i: list[np.ndarray] = []
    found_q2: list[np.ndarray] = []
    found_c: list[np.ndarray] = []
    for j in range(est.shape[1]):
        pending = np.arange(n)
        for direction in (1.0, -1.0):
            start = 0
            while start <= steps:
                if pending.size == 0:
                    break
                if j or direction < 0 or start:
                    check_deadline(deadline, n - pending.size)
                # At most SCAN_CANDIDATES (pose, step) pairs per chunk, so that a deadline is
                # checked every few tens of ms however many poses are pending; the first
                # accepted step per pose does not depend on the chunking.
                width = max(1, min(chunk, SCAN_CANDIDATES // pending.size))
                m = np.arange(start, min(start + width, steps + 1))
                start += width
                q1 = est[pending, j, None] + direction * alpha * m[None, :]
                rows = np.repeat(pending, m.size)
                q1f = q1.ravel()
                D, c2, s2 = branches(cf, rows, q1f)
                real = D >= 0
                idx_list, q1_list, q2_list = [], [], []
                for b in range(2):  # sigma = +1, -1
                    idx_list.append(rows[real])
                    q1_list.append(q1f[real])
                    q2_list.append(np.arctan2(s2[b], c2[b])[real])
                ci = np.concatenate(idx_list)
                cq1, cq2 = np.concatenate(q1_list), np.concatenate(q2_list)
                step_no = np.concatenate([np.tile(m, pending.size)[real]] * 2)
                cand = complete(robot, tg, ci, cq1, cq2, seed=seed, singular_tol=singular_tol)
                T = forward_kinematics(robot, cand.q.reshape(-1, 6)).reshape(-1, 2, 4, 4)
                # The paper's position error is that of frame 6 (P in eq. (2), the wrist): that is
                # why Table 5 shows ~1e-16 m beside 0.5-1 deg orientation errors.
                dp, dr = pose_errors(T @ T6_inv, T_goal6[ci][:, None])
                acc = (dp <= epsilon) & (dr <= gamma) & cand.ok[:, None]
                # First accepted step per pose (the scan order), then every solution at it.
                hit = acc.any(axis=1)
                first = np.full(n, np.iinfo(np.int64).max)
                np.minimum.at(first, ci[hit], step_no[hit])
                at_first = hit & (step_no == first[ci])
                for col in range(2):
                    keep = at_first & acc[:, col]
                    found_i.append(ci[keep])
                    found_q.append(cand.q[keep, col])
                    found_q2.append(cq2[keep])
                    found_c.append(np.full(int(keep.sum()), col))
                done = np.isin(pending, ci[hit])
                pending = pending[~done]
            if pending.size == 0:
                break
    return _result(robot, tg, seed, est, found_i, found_q, found_q2, found_c)


def _result(
    robot: Robot, tg: Targets, seed: np.ndarray | None, est: np.ndarray,
    found_i: list[np.ndarray], found_q: list[np.ndarray], found_q2: list[np.ndarray],
    found_c: list[np.ndarray],
) -> IKResult:
    """The batch result of the accepted solutions: poses ``found_i``, joint vectors ``found_q``
    (k, 6) [rad], their q2 before the limits, their elbow-axis columns; ``est`` the estimates."""
    fi = np.concatenate(found_i) if found_i else np.empty(0, dtype=np.int64)
    fq = np.concatenate(found_q) if found_q else np.empty((0, 6))
    fq2 = np.concatenate(found_q2) if found_q2 else np.empty(0)
    flip = np.concatenate(found_c) if found_c else np.empty(0, dtype=np.int64)
    _, t, gam = slot_signs(robot, tg, fi, fq[:, 0], fq2)
    e_bit = (t < 0).astype(np.int64)
    s_bit = (gam < 0).astype(np.int64)
    # Each accepted solution keeps its own elbow-axis flip (its column in `complete`).
    qq = np.repeat(fq[:, None, :], 2, axis=1)
    ok = np.ones(fi.size, dtype=bool)
    flags = np.zeros((fi.size, 2), dtype=np.int64)
    cand = Candidates(fi, qq, ok, flags)
    reasons, _, _ = reach_reasons(robot, tg)
    reasons = [r or "no step within +-sigma met epsilon and gamma" for r in reasons]
    res = assemble(robot, tg, cand, e_bit, s_bit, seed=seed, method="paper",
                   reasons=reasons, q1_estimates=est, accept=False, only_col=flip)
    return res
