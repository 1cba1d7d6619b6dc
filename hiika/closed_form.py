"""Closed-form IK for the HIIKA family: the elbow point from a line-sphere intersection.

E lies on the sphere |E - O| = d3, on the sphere |E - W| = d5 (whose intersection with the first
is the plane (E - O) . (W - O) = k) and on the plane (E - W) . z6 = c56 (axis 5 keeps its angle
to axis 6). The two planes meet in a line, the line meets the sphere in 0-2 points. Each elbow point
gives joints 1-2 by a two-axis subproblem about O (the shoulder flip), then joints 3-6 follow.
This is the independent cross-check of HIIKA and its speed reference.
"""

from __future__ import annotations

import math

import numpy as np

from .assembly import assemble, generic_result
from .completion import complete, complete_one
from .elementary import helper, kernel
from .level2 import polish_q12
from .result import N_SLOTS, IKResult
from .robot import Robot
from .subproblems import dot3, norm3, shoulder_batch, sp2_about
from .targets import REACHED, Targets, elbow_line, pose_frame, reach_reasons
from .verify import ORIENTATION_TOL, POSITION_TOL, fill_slots


def solve_analytic(
    robot: Robot, tg: Targets, *, seed: np.ndarray | None, singular_tol: float
) -> IKResult:
    """All IK solutions of a batch by the closed form (see the module docstring)."""
    g = robot.geometry
    h = g.axis_dirs
    n = tg.w.shape[0]
    # The line-sphere step is targets.elbow_line, as in the compiled generic pass.
    reasons, P0, t2 = reach_reasons(robot, tg)
    good = np.array([r == "" for r in reasons], dtype=bool)
    t = np.sqrt(np.maximum(t2, 0.0))
    idx = np.nonzero(good)[0]
    E = np.concatenate([P0[idx] + t[idx, None] * tg.line_dir[idx],
                        P0[idx] - t[idx, None] * tg.line_dir[idx]])
    pidx = np.concatenate([idx, idx])
    # At full stretch (or fully folded) the line touches the sphere at E* = +-d3 w / |w|: use it
    # exactly, so that W lies on axis 3 and joint 3 can follow the seed.
    nw = norm3(tg.w[pidx])
    scale = g.d3 + g.d5
    for radius, sgn in ((g.d3 + g.d5, 1.0), (abs(g.d3 - g.d5), 1.0 if g.d3 > g.d5 else -1.0)):
        at = np.nonzero(np.abs(nw - radius) <= 1e-12 * scale)[0]
        Es = sgn * g.d3 * tg.w[pidx[at]] / nw[at, None]
        plane = np.abs(dot3(Es - tg.w[pidx[at]], tg.z[pidx[at]]) - g.c56)
        exact = plane <= 1e-12 * scale
        E[at[exact]] = Es[exact]
    e_bit = np.repeat([0, 1], idx.size)
    qs, cs4, gam2 = shoulder_batch(robot.constants, np.ascontiguousarray(E))
    q1, q2 = qs[:, :, 0].copy(), qs[:, :, 1].copy()
    cs = tuple(cs4[:, :, i].copy() for i in range(4))
    reach = gam2 >= -(1e-12 * g.d3) ** 2
    # E on axis 1 (shoulder singularity): q1 is free; take it from the seed or mid-range.
    e_perp = norm3(E - np.multiply.outer(E @ h[0], h[0]))
    free1 = e_perp <= 1e-13 * g.d3
    if free1.any():
        ref = (0.5 * (robot.q_min[0] + robot.q_max[0]) if seed is None
               else seed[pidx[free1], 0])
        q1[free1] = np.asarray(ref)[..., None] if np.ndim(ref) else ref
        cs[0][free1], cs[1][free1] = np.cos(q1[free1]), np.sin(q1[free1])
    keep = np.concatenate([reach, reach])
    cidx = np.concatenate([pidx, pidx])[keep]
    cq1 = np.concatenate([q1[:, 0], q1[:, 1]])[keep]
    cq2 = np.concatenate([q2[:, 0], q2[:, 1]])[keep]
    ce = np.concatenate([e_bit, e_bit])[keep]
    c12 = [np.concatenate([x[:, 0], x[:, 1]])[keep] for x in cs]
    cs = np.repeat([0, 1], pidx.size)[keep]
    # Near a tangent line (two elbow points about to merge) t = sqrt(t^2) keeps half the digits;
    # guarded Newton steps on the two elbow conditions restore them.
    # Far from the tangent (|t| well above rounding of t^2) the roots are already at rounding
    # level: polish only the candidates near it.
    near = np.nonzero(t[cidx] < 1e-4 * g.d3)[0]
    if near.size:
        pq1, pq2, _ = polish_q12(robot, tg, cidx[near], cq1[near], cq2[near])
        cq1[near], cq2[near] = pq1, pq2
        c12[0][near], c12[1][near] = np.cos(pq1), np.sin(pq1)
        c12[2][near], c12[3][near] = np.cos(pq2), np.sin(pq2)
    cand = complete(robot, tg, cidx, cq1, cq2, seed=seed, singular_tol=singular_tol,
                    cs12=(c12[0], c12[1], c12[2], c12[3]))
    for i in np.unique(pidx[~reach]):
        if not reach[pidx == i].any():
            reasons[i] = "elbow point not reachable by the shoulder joints"
    return assemble(robot, tg, cand, ce, cs, seed=seed, method="analytic", reasons=reasons,
                    q1_estimates=np.empty((n, 0)))


def solve_analytic_generic(
    robot: Robot, T: np.ndarray, *, seed: np.ndarray | None, singular_tol: float
) -> tuple[IKResult, np.ndarray]:
    """The closed form for the generic poses of a batch in one compiled pass.

    Generic poses (see :func:`hiika.closed_form.analytic_generic`: in reach, away from every
    singular set and every special case of :func:`solve_analytic`, all 8 solutions meeting the
    FK bounds) are solved here, with the same subproblems and the same verification as
    :func:`solve_analytic`; the others are left to it.

    Args:
        robot: The arm.
        T: Tool poses (n, 4, 4), checked.
        seed: Seeds (n, 6) or None.
        singular_tol: Relative tolerance that flags a singularity.

    Returns:
        ``(result, special)``: the batch result, valid where ``special`` (n,) is False.
    """
    n = T.shape[0]
    q = np.empty((n, N_SLOTS, 6))
    within = np.empty((n, N_SLOTS), dtype=bool)
    dp = np.empty((n, N_SLOTS))
    dr = np.empty((n, N_SLOTS))
    has_seed = seed is not None
    special = analytic_generic(
        robot.constants, float(singular_tol), POSITION_TOL, ORIENTATION_TOL,
        np.ascontiguousarray(T), np.ascontiguousarray(seed) if has_seed else np.zeros((1, 6)),
        has_seed, q, within, dp, dr,
    )
    return generic_result(q, within, dp, dr, "analytic", np.empty((n, 0))), special


@helper
def _elbow_line(arm, w, z):
    """The line of elbow points against the sphere (:func:`hiika.targets.elbow_line`), generic.

    ``w`` = W - O and ``z`` axis 6, (3,). Returns ``(P0, P1, P2, t)``: the line point nearest O
    [m] and the half chord t [m], or t = -1 for the closed form's special cases: out of reach,
    at full stretch or fully folded, or near the tangent (the general path polishes (q1, q2)).
    """
    d3, d5 = arm.d3, arm.d5
    scale = d3 + d5
    P0, P1, P2, t2, code = elbow_line(arm, w, z)
    nw = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if (code != REACHED or abs(nw - (d3 + d5)) <= 1e-12 * scale
            or abs(nw - abs(d3 - d5)) <= 1e-12 * scale):
        return 0.0, 0.0, 0.0, -1.0  # out of reach, or at full stretch / fully folded
    t = math.sqrt(t2) if t2 > 0.0 else 0.0
    if t < 1e-4 * d3:  # near the tangent
        return P0, P1, P2, -1.0
    return P0, P1, P2, t


@helper
def _elbow_slots(arm, singular_tol, w, R06, ld, P0, P1, P2, t, seed3, has_seed, qi, q12, cs12,
                 q34, cs34):
    """Both elbow points E = P +- t L, both shoulder flips, joints 3-6: the 8 slots of ``qi``.

    Returns False where the shoulder subproblem is at its limit, E is on axis 1 (q1 free), the
    elbow-axis subproblem fails or a solution is flagged singular.
    """
    h, d3 = arm.h, arm.d3
    for e in range(2):
        sg = t if e == 0 else -t
        Ex, Ey, Ez = P0 + sg * ld[0], P1 + sg * ld[1], P2 + sg * ld[2]
        gam2 = sp2_about(arm.hs, arm.ax, 0, 1, arm.pel, Ex, Ey, Ez, q12, cs12, 0)
        Eh = Ex * h[0, 0] + Ey * h[0, 1] + Ez * h[0, 2]
        x0, x1, x2 = Ex - Eh * h[0, 0], Ey - Eh * h[0, 1], Ez - Eh * h[0, 2]
        if gam2 < -(1e-12 * d3) ** 2 or math.sqrt(x0 * x0 + x1 * x1 + x2 * x2) <= 1e-13 * d3:
            return False
        for col in range(2):
            slot = 4 * e + 2 * col
            ok, f = complete_one(
                arm, singular_tol, w, R06, ld, q12[0, col, 0], q12[0, col, 1], cs12[0, col, 0],
                cs12[0, col, 1], cs12[0, col, 2], cs12[0, col, 3], seed3, has_seed,
                qi[slot:slot + 2], q34, cs34)
            if not ok or f != 0:
                return False
    return True


@kernel
def analytic_generic(K, singular_tol, pos_tol, ori_tol, T, seed, has_seed, q, within, dp, dr):
    """The closed form (see :func:`solve_analytic`) for the generic poses of a batch, in one pass.

    A pose is generic when none of the closed form's special cases applies: it is within reach
    with a line that crosses the sphere well away from its tangent, neither elbow point is on
    axis 1 or at full stretch, no solution is within ``singular_tol`` of a singular set, and all
    8 solutions meet the FK bounds. For those, the 8 slots are filled here: ``q`` (n, 8, 6) [rad]
    mapped into the limits, ``within``, ``dp`` [m], ``dr`` [rad] (n, 8). Every other pose is
    returned as special, its outputs unspecified, for the general (numpy) path.

    Args:
        K: The arm's record (:mod:`hiika.constants`).
        singular_tol: Relative tolerance of the singularity flags.
        pos_tol, ori_tol: The accuracy bounds [m], [rad].
        T: Tool poses (n, 4, 4); seed (n, 6) when ``has_seed``.

    Returns:
        ``special`` (n,) bool.
    """
    arm = K[0]
    n = T.shape[0]
    special = np.zeros(n, dtype=np.bool_)
    q12 = np.empty((1, 2, 2))
    cs12 = np.empty((1, 2, 4))
    q34 = np.empty((1, 2, 2))
    cs34 = np.empty((1, 2, 4))
    A = np.empty((3, 4))
    R06 = np.empty((3, 3))
    Tp = np.empty(3)
    TR = np.empty((3, 3))
    w = np.empty(3)
    ld = np.empty(3)
    S = np.empty((2, 6))
    z = np.empty(3)
    for i in range(n):
        if not pose_frame(arm, T[i], A, R06, w, z, ld, Tp, TR):
            special[i] = True
            continue
        P0, P1, P2, t = _elbow_line(arm, w, z)
        if t < 0.0 or not _elbow_slots(arm, singular_tol, w, R06, ld, P0, P1, P2, t,
                                       seed[i, 2] if has_seed else 0.0, has_seed, q[i], q12,
                                       cs12, q34, cs34):
            special[i] = True
            continue
        special[i] = not fill_slots(arm, q[i], within[i], dp[i], dr[i],
                                    seed[i] if has_seed else seed[0], has_seed, Tp, TR, S,
                                    pos_tol, ori_tol)
    return special
