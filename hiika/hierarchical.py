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

from .completion import chain_constants, complete, complete_one
from .elementary import kernel
from .level1 import elbow_at_start, estimate_q1, reach
from .level2 import coefficients, elbow_point, polish_one, polish_q12
from .level2_search import find_roots_fast, pose_roots, scratch
from .result import N_SLOTS, IKResult
from .robot import Robot
from .slots import assemble, elbow_bit, generic_result, shoulder_gamma
from .special_poses import partners, shoulder_singular, stretched
from .subproblems import cross, rot_about, rotation, sp2_about
from .targets import Targets, per_robot, pose_constants, pose_frame
from .verify import ORIENTATION_TOL, POSITION_TOL, dh_constants, fill_slots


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
    g = robot.geometry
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
    E_rel = rotation(g.axis_dirs[0], q1) @ rotation(g.axis_dirs[1], q2) @ (g.elbow - g.shoulder)
    t = elbow_bit(tg, idx, E_rel)
    gam = shoulder_gamma(robot, q2)
    idx, q1, q2, E_rel, t, gam = partners(robot, tg, idx, q1, q2, E_rel, t, gam, res <= 1e-10)
    e_bit = (t < 0).astype(np.int64)
    s_bit = (gam < 0).astype(np.int64)
    flip_first = np.where(np.abs(gam) < np.abs(t), 2, 4)
    cand = complete(robot, tg, idx, q1, q2, seed=seed, singular_tol=singular_tol)
    return assemble(robot, tg, cand, e_bit, s_bit, seed=seed, method="hiika", reasons=None,
                    q1_estimates=est, flip_first=flip_first)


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
    d3, d5, c56, wrist6, z6, Tbi, Bi, BRt = pose_constants(robot)
    E_start, starts, radial, half, cm, cmh, cmx = generic_constants(robot)
    special = hiika_generic(
        *chain_constants(robot), d3, d5, c56, float(singular_tol), wrist6, z6, Tbi, Bi,
        *dh_constants(robot), BRt, robot.q_min, robot.q_max, POSITION_TOL, ORIENTATION_TOL,
        E_start, starts, radial, half, float(delta), int(tau), cm, cmh, cmx, int(grid), 24, 12, T,
        seed if has_seed else np.zeros((1, 6)), has_seed, q, within, dp, dr, est,
    )
    return generic_result(q, within, dp, dr, "hiika", est), special


@per_robot
def generic_constants(robot: Robot) -> tuple[
    np.ndarray, np.ndarray, float, float, np.ndarray, np.ndarray, np.ndarray,
]:
    """Level 1's starts and the level-2 coefficient vectors of :func:`hiika_generic`.

    Returns:
        ``(E_start, q1_start, radial, half, cm, cmh, cmx)``, see :func:`hiika_generic`.
    """
    g = robot.geometry
    h1, h2 = g.axis_dirs[0], g.axis_dirs[1]
    p = g.elbow - g.shoulder
    m_a = (p @ h2) * h2
    cm = np.array([m_a, p - m_a, cross(h2, p)])
    cmx = np.array([cross(mj, h1) for mj in cm])
    starts = np.array([robot.q_min[0], robot.q_max[0]])
    E_start = np.array([elbow_at_start(robot, float(s)) for s in starts])
    q4_lim = float(np.max(np.abs([robot.q_min[3], robot.q_max[3]])))
    half = min(q4_lim, float(np.deg2rad(89.0)))
    radial = float(np.sqrt(max(g.d5**2 - g.c56**2, 0.0)))
    return E_start, starts, radial, half, cm, cm @ h1, cmx


@kernel
def hiika_generic(h, hs, ax, O, E0, p45, ua, ub, vs, d3, d5, c56, singular_tol, wrist6, z6,
                  Tbi, Bi, a, ca, sa, d, off, b, BRt, lo, hi, pos_tol, ori_tol,
                  E_start, q1_start, radial, half, delta, tau, cm, cmh, cmx,
                  grid, domain_grid, iters, T, seed, has_seed, q, within, dp, dr, est):
    """HIIKA for the generic poses of a batch (see the module docstring).

    Args:
        h ... ori_tol: As :func:`hiika.closed_form.analytic_generic`.
        E_start: Level 1's start elbow points (2, 3) [m], joint 1 at ``q1_start`` (2,) [rad].
        radial, half, delta, tau: Level 1's circle radius [m], cone half-angle [rad], stop
            distance [m] and iteration limit.
        cm, cmh, cmx: The level-2 coefficient vectors m_j (3, 3), m_j . h1 (3,), m_j x h1 (3, 3)
            (see :func:`hiika.level2.coefficients`).
        grid, domain_grid, iters: The search's samples per loop of g and of D, Illinois steps.
        T: Tool poses (n, 4, 4); seed (n, 6) when ``has_seed``.
        q, within, dp, dr: Outputs (n, 8, 6) [rad], (n, 8), (n, 8) [m], (n, 8) [rad].
        est: Output level-1 estimates (n, 2 + has_seed) [rad] (the seed's q1 first).

    Returns:
        ``special`` (n,) bool: poses left to the general path (their outputs unspecified).
    """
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
    pel = np.empty(3)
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
    for r in range(3):
        pel[r] = E0[r] - O[r]
    n01 = np.empty(3)
    n01[0] = h[0, 1] * h[1, 2] - h[0, 2] * h[1, 1]
    n01[1] = h[0, 2] * h[1, 0] - h[0, 0] * h[1, 2]
    n01[2] = h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0]
    scale = d3 + d5
    ch, sh = math.cos(half), math.sin(half)
    off_est = 1 if has_seed else 0
    for i in range(n):
        if not pose_frame(T[i], Tbi, Bi, BRt, wrist6, z6, O, A, R06, w, z, ld, Tp, TR):
            special[i] = True
            continue
        ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
        nw = math.sqrt(ww)
        # Out of reach (the general path gives the reason), or near full stretch / fully
        # folded, or an elbow point on axis 1 (q1 free): the general path's special cases.
        if (nw > scale - 1e-9 * scale or nw < abs(d3 - d5) + 1e-9 * scale):
            special[i] = True
            continue
        on_axis = False
        for sg in (1.0, -1.0):
            x0 = sg * d3 * h[0, 0] - w[0]
            x1 = sg * d3 * h[0, 1] - w[1]
            x2 = sg * d3 * h[0, 2] - w[2]
            r1 = abs(x0 * x0 + x1 * x1 + x2 * x2 - d5 * d5) / (d5 * d5)
            r2 = abs(x0 * z[0] + x1 * z[1] + x2 * z[2] - c56) / d5
            on_axis |= r1 <= 1e-9 and r2 <= 1e-9
        if on_axis:
            special[i] = True
            continue
        # Level 1: the two estimates of q1 (Fig. 6), after the seed's.
        if has_seed:
            est[i, 0] = seed[i, 0]
        for r in range(3):
            W[r] = w[r] + O[r]
        for col in range(2):
            e0, e1, e2 = reach(E_start[col, 0], E_start[col, 1], E_start[col, 2], W, z, O,
                                c56, radial, d3, d5, ch, sh, delta, tau)
            sp2_about(hs, ax, 0, 1, pel, e0 - O[0], e1 - O[1], e2 - O[2], q12, cs12, 0)
            ok0 = lo[1] <= q12[0, 0, 1] <= hi[1]
            ok1 = lo[1] <= q12[0, 1, 1] <= hi[1]
            if ok0 != ok1:
                pick = 0 if ok0 else 1
            else:
                st = q1_start[col]
                da = abs((q12[0, 0, 0] - st + math.pi) % (2.0 * math.pi) - math.pi)
                db = abs((q12[0, 1, 0] - st + math.pi) % (2.0 * math.pi) - math.pi)
                pick = 1 if db < da else 0
            est[i, off_est + col] = q12[0, pick, 0]
        # Level 2: the coefficients (affine in cos q1, sin q1), then every root.
        for j in range(3):
            for v, row in ((w, 3 * j), (z, 9 + 3 * j)):
                vh = v[0] * h[0, 0] + v[1] * h[0, 1] + v[2] * h[0, 2]
                x0 = cmh[j] * vh
                m[row] = x0
                m[row + 1] = (v[0] * cm[j, 0] + v[1] * cm[j, 1] + v[2] * cm[j, 2]) - x0
                m[row + 2] = -(v[0] * cmx[j, 0] + v[1] * cmx[j, 1] + v[2] * cmx[j, 2])
        m[18] = 0.5 * (d3 * d3 + ww - d5 * d5)
        m[19] = -(w[0] * z[0] + w[1] * z[1] + w[2] * z[2]) - c56
        nr, over = pose_roots(m, d5, est[i, 0], grid, domain_grid, iters, rq1, rq2, SR)
        if over or nr != 4:
            special[i] = True
            continue
        # The polish, then the slot bits: each root must fill its own (elbow, shoulder) pair.
        kk = m[18]
        kz = -m[19]
        tol = 1e-15 * scale * scale
        exact = True
        for j in range(4):
            rq1[j], rq2[j], fn = polish_one(hs, ax, pel, w, z, kk, kz, rq1[j], rq2[j], tol)
            res[j] = fn / (scale * scale)
            exact &= res[j] <= 1e-10
        if not exact:
            special[i] = True
            continue
        order[:] = np.argsort(res, kind="mergesort")
        used = 0
        bad = False
        for jj in range(4):
            j = order[jj]
            c1, s1, c2, s2 = math.cos(rq1[j]), math.sin(rq1[j]), math.cos(rq2[j]), math.sin(rq2[j])
            e0, e1, e2 = elbow_point(hs, ax, pel, c1, s1, c2, s2)
            t = e0 * ld[0] + e1 * ld[1] + e2 * ld[2]
            b0, b1, b2 = rot_about(hs, ax, 1, c2, s2, pel[0], pel[1], pel[2])
            gam = b0 * n01[0] + b1 * n01[1] + b2 * n01[2]  # see slots.shoulder_gamma
            key = 2 * (1 if t < 0 else 0) + (1 if gam < 0 else 0)
            if used & (1 << key):
                bad = True
                break
            used |= 1 << key
            ok, f = complete_one(
                h, hs, ax, O, E0, p45, ua, ub, vs, d3, d5, singular_tol, w, R06, ld,
                rq1[j], rq2[j], c1, s1, c2, s2, seed[i, 2] if has_seed else 0.0, has_seed,
                q[i, 2 * key:2 * key + 2], q34, cs34)
            if not ok or f != 0:
                bad = True
                break
        if bad:
            special[i] = True
            continue
        special[i] = not fill_slots(q[i], within[i], dp[i], dr[i],
                                    seed[i] if has_seed else seed[0], has_seed, lo, hi, a, ca,
                                    sa, d, off, b, Tp, TR, S, pos_tol, ori_tol)
    return special
