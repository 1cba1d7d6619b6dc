"""HIIKA: level 1 (the constrained reaching estimate of joint 1), then level 2 (the exact search).

Two paths with the same steps. :func:`solve_hiika_generic` solves the ordinary poses of a batch in
one compiled pass, one pose at a time (:func:`hiika_generic`); :func:`solve_hiika` is the general
path, vectorised over a batch, with the special poses (:mod:`hiika.special_poses`). A pose is
ordinary when the search gives exactly 4 roots, each exact after the polish and each filling its
own (elbow point, shoulder flip) pair, with no singular flag and all 8 slots meeting the bounds;
any other pose goes to the general path.
"""

from __future__ import annotations

import math

import numpy as np

from .assembly import assemble, generic_result
from .completion import complete, complete_one
from .elementary import helper, kernel
from .level1 import estimate_one, estimate_q1
from .level2 import coefficients, coefficients_one, polish_one, polish_q12
from .level2_search import find_roots_fast, pose_roots, scratch
from .result import N_SLOTS, IKResult
from .robot import Robot
from .slots import slot_signs, slot_signs_one
from .special_poses import partners, shoulder_singular, stretched
from .targets import Targets, pose_frame
from .verify import ORIENTATION_TOL, POSITION_TOL, fill_slots


def solve_hiika(
    robot: Robot,
    tg: Targets,
    *,
    seed: np.ndarray | None,
    singular_tol: float,
    delta: float = 1e-7,
    tau: int = 5,
    grid: int = 24,
) -> IKResult:
    """Every exact IK solution of a batch by HIIKA's two levels.

    Args:
        robot: The arm.
        tg: Targets of n poses.
        seed: Seeds (n, 6) or None; a seed's q1 is the first estimate (a path's previous point).
        singular_tol: Relative tolerance that flags a singularity.
        delta: Level-1 position tolerance [m] (Table 4).
        tau: Level-1 iteration limit (Table 4).
        grid: Samples per loop of the level-2 residual.
    """
    est = estimate_q1(robot, tg, delta=delta, tau=tau)
    if seed is not None:
        est = np.concatenate([seed[:, :1], est], axis=1)
    cf = coefficients(robot, tg)
    anchor = est[:, 0] if est.shape[1] else np.zeros(est.shape[0])
    idx, q1, q2 = find_roots_fast(cf.M, cf.d5, anchor, grid)
    idx, q1, q2 = shoulder_singular(robot, tg, cf, idx, q1, q2, est, grid)
    idx, q1, q2 = stretched(robot, tg, idx, q1, q2)
    q1, q2, res = polish_q12(robot, tg, idx, q1, q2)
    # Best first: where candidates compete for a slot, the exact one must win it.
    order = np.argsort(res, kind="stable")
    idx, q1, q2, res = idx[order], q1[order], q2[order], res[order]
    E_rel, t, gam = slot_signs(robot, tg, idx, q1, q2)
    idx, q1, q2, E_rel, t, gam, exact = partners(robot, tg, idx, q1, q2, E_rel, t, gam,
                                                 res <= 1e-10)
    e_bit = (t < 0).astype(np.int64)
    s_bit = (gam < 0).astype(np.int64)
    flip_first = np.where(np.abs(gam) < np.abs(t), 2, 4)
    cand = complete(robot, tg, idx, q1, q2, seed=seed, singular_tol=singular_tol)
    return assemble(robot, tg, cand, e_bit, s_bit, seed=seed, method="hiika", reasons=None,
                    q1_estimates=est, flip_first=flip_first, rank=(~exact).astype(np.int64),
                    partner_tol=singular_tol)


def solve_hiika_generic(
    robot: Robot,
    T: np.ndarray,
    *,
    seed: np.ndarray | None,
    singular_tol: float,
    delta: float = 1e-7,
    tau: int = 5,
    grid: int = 24,
) -> tuple[IKResult, np.ndarray]:
    """HIIKA for the generic poses of a batch in one compiled pass (see :func:`hiika_generic`).

    Args:
        robot: The arm.
        T: Tool poses (n, 4, 4), checked, C-contiguous.
        seed: Seeds (n, 6) or None.
        singular_tol, delta, tau, grid: As :func:`solve_hiika`.

    Returns:
        ``(result, special)``: the batch result, valid where ``special`` (n,) is False.
    """
    n = T.shape[0]
    q = np.empty((n, N_SLOTS, 6))
    within = np.empty((n, N_SLOTS), dtype=bool)
    dp = np.empty((n, N_SLOTS))
    dr = np.empty((n, N_SLOTS))
    has_seed = seed is not None
    est = np.empty((n, 3 if has_seed else 2))
    special = hiika_generic(
        robot.constants, float(singular_tol), POSITION_TOL, ORIENTATION_TOL, float(delta),
        int(tau), int(grid), 24, 12, T, seed if has_seed else np.zeros((1, 6)), has_seed,
        q, within, dp, dr, est,
    )
    return generic_result(q, within, dp, dr, "hiika", est), special


@helper
def _special_case(arm, w, z):
    """Whether a pose is one of the general path's special cases (w = W - O, z axis 6, (3,)).

    Out of reach (the general path gives the reason), near full stretch or fully folded, or an
    elbow point on axis 1 (q1 free).
    """
    d3, d5, c56, h = arm.d3, arm.d5, arm.c56, arm.h
    scale = d3 + d5
    nw = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if nw > scale - 1e-9 * scale or nw < abs(d3 - d5) + 1e-9 * scale:
        return True
    on_axis = False
    for sg in (1.0, -1.0):
        x0 = sg * d3 * h[0, 0] - w[0]
        x1 = sg * d3 * h[0, 1] - w[1]
        x2 = sg * d3 * h[0, 2] - w[2]
        r1 = abs(x0 * x0 + x1 * x1 + x2 * x2 - d5 * d5) / (d5 * d5)
        r2 = abs(x0 * z[0] + x1 * z[1] + x2 * z[2] - c56) / d5
        on_axis |= r1 <= 1e-9 and r2 <= 1e-9
    return on_axis


@helper
def _polish_roots(arm, w, z, m, rq1, rq2, res):
    """The Newton polish of the pose's 4 roots (rq1, rq2) in place; whether all are exact.

    ``m`` (20,) holds the pose's level-2 coefficients; ``res`` (4,) receives the residuals
    relative to (d3 + d5)^2.
    """
    scale = arm.d3 + arm.d5
    kk = m[18]
    kz = -m[19]
    tol = 1e-15 * scale * scale
    exact = True
    for j in range(4):
        rq1[j], rq2[j], fn = polish_one(arm, w, z, kk, kz, rq1[j], rq2[j], tol)
        res[j] = fn / (scale * scale)
        exact &= res[j] <= 1e-10
    return exact


@helper
def _complete_roots(arm, singular_tol, w, R06, ld, rq1, rq2, order, seed3, has_seed, qi, q34,
                    cs34):
    """Joints 3-6 of the pose's 4 roots, best first, into their slots of ``qi`` (8, 6).

    Returns False where two roots aim at one (elbow point, shoulder flip) pair, the elbow-axis
    subproblem fails or a solution is flagged singular: the pose is then special.
    """
    used = 0
    for jj in range(4):
        j = order[jj]
        c1, s1, c2, s2 = math.cos(rq1[j]), math.sin(rq1[j]), math.cos(rq2[j]), math.sin(rq2[j])
        _, _, _, t, gam = slot_signs_one(arm, ld, c1, s1, c2, s2)
        key = 2 * (1 if t < 0 else 0) + (1 if gam < 0 else 0)
        if used & (1 << key):
            return False
        used |= 1 << key
        ok, f = complete_one(arm, singular_tol, w, R06, ld, rq1[j], rq2[j], c1, s1, c2, s2,
                             seed3, has_seed, qi[2 * key:2 * key + 2], q34, cs34)
        if not ok or f != 0:
            return False
    return True


@kernel
def hiika_generic(K, singular_tol, pos_tol, ori_tol, delta, tau, grid, domain_grid, iters, T,
                  seed, has_seed, q, within, dp, dr, est):
    """HIIKA for the generic poses of a batch (see the module docstring).

    Args:
        K: The arm's record (:mod:`hiika.constants`).
        singular_tol: Relative tolerance of the singularity flags.
        pos_tol, ori_tol: The accuracy bounds [m], [rad].
        delta, tau: Level 1's stop distance [m] and iteration limit.
        grid, domain_grid, iters: The search's samples per loop of g and of D, Illinois steps.
        T: Tool poses (n, 4, 4); seed (n, 6) when ``has_seed``.
        q, within, dp, dr: Outputs (n, 8, 6) [rad], (n, 8), (n, 8) [m], (n, 8) [rad].
        est: Output level-1 estimates (n, 2 + has_seed) [rad] (the seed's q1 first).

    Returns:
        ``special`` (n,) bool: poses left to the general path (their outputs unspecified).
    """
    arm = K[0]
    n = T.shape[0]
    special = np.zeros(n, dtype=np.bool_)
    A = np.empty((3, 4))
    R06 = np.empty((3, 3))
    Tp = np.empty(3)
    TR = np.empty((3, 3))
    w = np.empty(3)
    z = np.empty(3)
    W = np.empty(3)
    ld = np.empty(3)
    S = np.empty((2, 6))
    m = np.empty(20)
    q12 = np.empty((1, 2, 2))
    cs12 = np.empty((1, 2, 4))
    q34 = np.empty((1, 2, 2))
    cs34 = np.empty((1, 2, 4))
    rq1 = np.empty(8)
    rq2 = np.empty(8)
    res = np.empty(4)
    order = np.empty(4, dtype=np.int64)
    SR = scratch(grid, domain_grid)
    off_est = 1 if has_seed else 0
    for i in range(n):
        if not pose_frame(arm, T[i], A, R06, w, z, ld, Tp, TR) or _special_case(arm, w, z):
            special[i] = True
            continue
        # Level 1: the two estimates of q1 (Fig. 6), after the seed's.
        if has_seed:
            est[i, 0] = seed[i, 0]
        for r in range(3):
            W[r] = w[r] + arm.O[r]
        for col in range(2):
            est[i, off_est + col] = estimate_one(arm, W, z, col, delta, tau, q12, cs12)
        # Level 2: the coefficients (affine in cos q1, sin q1), then every root, polished; each
        # root must fill its own (elbow point, shoulder flip) pair.
        coefficients_one(arm, w, z, m)
        nr, over = pose_roots(m, arm.d5, est[i, 0], grid, domain_grid, iters, rq1, rq2, SR)
        if over or nr != 4 or not _polish_roots(arm, w, z, m, rq1, rq2, res):
            special[i] = True
            continue
        order[:] = np.argsort(res, kind="mergesort")
        if not _complete_roots(arm, singular_tol, w, R06, ld, rq1, rq2, order,
                               seed[i, 2] if has_seed else 0.0, has_seed, q[i], q34, cs34):
            special[i] = True
            continue
        special[i] = not fill_slots(arm, q[i], within[i], dp[i], dr[i],
                                    seed[i] if has_seed else seed[0], has_seed, Tp, TR, S,
                                    pos_tol, ori_tol)
    return special
