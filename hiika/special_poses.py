"""HIIKA's special poses: where the 1-D search alone cannot give every branch exactly.

An elbow point on axis 1 (q1 free, :func:`shoulder_singular`), the wrist at full stretch or fully
folded (q3 free, :func:`stretched`), and roots whose partner branch is lost to rounding
(:func:`partners`). Each replaces or adds (pose, q1, q2) candidates before joints 3-6 follow.
"""

from __future__ import annotations

import numpy as np

from .level2 import Coeffs, polish_q12
from .level2_search import other_branch_roots
from .robot import Robot
from .slots import slot_signs
from .subproblems import axis_angle, dot3, norm3, shoulder_batch
from .targets import Targets


def shoulder_singular(
    robot: Robot,
    tg: Targets,
    cf: Coeffs,
    idx: np.ndarray,
    q1: np.ndarray,
    q2: np.ndarray,
    est: np.ndarray,
    grid: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots for poses with an elbow point exactly on axis 1 (q2 = 0 or pi on the paper arm).

    There every q1 solves the level-2 equation on one q2 branch: g vanishes along it up to
    rounding, and the scan's roots there are noise. For such a pose the scan's roots are
    replaced by (a) one representative of that elbow point at the first estimate of q1 (the
    seed's q1 when there is one), and (b) the roots of g on the other q2 branch, found by the
    compiled search on that branch alone (:func:`hiika.level2_search.other_branch_roots`).
    """
    g = robot.geometry
    h1 = g.axis_dirs[0]
    p = g.elbow - g.shoulder
    add_i, add_q1, add_q2 = [], [], []
    special = np.zeros(tg.w.shape[0], dtype=bool)
    for sgn in (1.0, -1.0):
        Es = sgn * g.d3 * h1
        d = Es - tg.w
        r1 = np.abs(dot3(d, d) - g.d5**2) / g.d5**2
        r2 = np.abs(dot3(d, tg.z) - g.c56) / g.d5
        hit = np.nonzero((r1 <= 1e-12) & (r2 <= 1e-12) & ~special)[0]
        if not hit.size:
            continue
        special[hit] = True
        q2s = float(axis_angle(robot.constants, 1, p, Es))
        add_i.append(hit)
        add_q1.append(est[hit, 0] if est.shape[1] else np.zeros(hit.size))
        add_q2.append(np.full(hit.size, q2s))

        count, q1_all, q2_all = other_branch_roots(
            np.ascontiguousarray(cf.M[:, hit]), cf.d5, q2s, int(grid), 12)
        found = np.arange(q1_all.shape[1]) < count[:, None]
        rows, x, q2o = np.nonzero(found)[0], q1_all[found], q2_all[found]
        # Where the two branches meet, the other branch passes through the axis-1 elbow point:
        # such a root is the representative's family again, not a new solution.
        E_o = slot_signs(robot, tg, hit[rows], x, q2o)[0]
        new = norm3(E_o - Es) > 1e-7 * g.d3
        add_i.append(hit[rows][new])
        add_q1.append(x[new])
        add_q2.append(q2o[new])
    return _replace_roots(idx, q1, q2, special, add_i, add_q1, add_q2)


def stretched(
    robot: Robot, tg: Targets, idx: np.ndarray, q1: np.ndarray, q2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact (q1, q2) for poses with the wrist at full stretch or fully folded (q4 = 0 or pi).

    There the elbow circle degenerates to the point E* = +-d3 w/|w| and the level-2 residual
    only touches zero inside a domain interval of vanishing width, where q2 = f(sqrt(D)) keeps
    only half the digits. The elbow point being known, the shoulder subproblem gives (q1, q2)
    exactly, which also lets joint 3 follow the seed (the arm's self-motion there).
    """
    g = robot.geometry
    nw = norm3(tg.w)
    scale = g.d3 + g.d5
    add_i, add_q1, add_q2 = [], [], []
    special = np.zeros(nw.shape, dtype=bool)
    found = np.bincount(idx, minlength=nw.size)
    for reach, sgn in ((g.d3 + g.d5, 1.0), (abs(g.d3 - g.d5), 1.0 if g.d3 > g.d5 else -1.0)):
        near = np.abs(nw - reach) <= 1e-9 * scale
        if not near.any():
            continue
        hit = np.nonzero(near & ~special)[0]
        Es = sgn * g.d3 * tg.w[hit] / nw[hit, None]
        exact = (np.abs(nw[hit] - reach) <= 1e-12 * scale) & (
            np.abs(dot3(Es - tg.w[hit], tg.z[hit]) - g.c56) <= 1e-12 * scale
        )
        # Exactly stretched: E* is the elbow point and replaces the scan's roots. Nearly
        # stretched with roots lost to rounding in D: E* is a start for the Newton polish.
        lost = ~exact & (found[hit] < 4)
        special[hit[exact]] = True
        use = exact | lost
        hit, Es = hit[use], Es[use]
        qs, _, gam2 = shoulder_batch(robot.constants, np.ascontiguousarray(Es))
        ok = gam2 >= -(1e-12 * g.d3) ** 2
        for col in range(2):
            add_i.append(hit[ok])
            add_q1.append(qs[ok, col, 0])
            add_q2.append(qs[ok, col, 1])
    return _replace_roots(idx, q1, q2, special, add_i, add_q1, add_q2)


def partners(robot, tg, idx, q1, q2, E_rel, t, gam, exact):
    """Add the missing partners of exact roots: the other shoulder branch, the other elbow point.

    Both shoulder branches of one elbow point E are the two solutions of the shoulder
    subproblem R1 R2 p = E (the paper's two solutions of joint 1), and the two elbow points are
    mirror images along their line, E' = E - 2 t L. Where the scan found a root but not its
    partner (two roots closer than rounding lets the residual tell apart, near full stretch or
    where the elbow points merge), the partner follows exactly from E. Candidates are ordered
    exact first; the partners are inserted after the exact ones, and ``exact`` is returned
    with the candidates (the partners are exact).
    """
    g = robot.geometry
    n = tg.w.shape[0]
    for kind in ("shoulder", "elbow"):
        e_bit = (t < 0).astype(np.int64)
        s_bit = (gam < 0).astype(np.int64)
        have = np.zeros((n, 2, 2), dtype=bool)
        have[idx[exact], e_bit[exact], s_bit[exact]] = True
        if kind == "shoulder":
            lonely = exact & ~have[idx, e_bit, 1 - s_bit]
        else:
            lonely = exact & ~have[idx, 1 - e_bit, s_bit]
        sel = np.nonzero(lonely)[0]
        if not sel.size:
            continue
        E_new = E_rel[sel]
        if kind == "elbow":
            E_new = E_new - 2.0 * t[sel, None] * tg.line_dir[idx[sel]]
        qs, _, gam2 = shoulder_batch(robot.constants, np.ascontiguousarray(E_new))
        a, b = qs[:, :, 0], qs[:, :, 1]
        # The shoulder partner takes the other column; the elbow partner the same shoulder bit.
        col = (1 - s_bit[sel]) if kind == "shoulder" else s_bit[sel]
        ok = gam2 >= -(1e-12 * g.d3) ** 2
        sel, col = sel[ok], col[ok]
        rows = np.arange(sel.size)
        nq1, nq2, res = polish_q12(robot, tg, idx[sel], a[ok][rows, col], b[ok][rows, col])
        good = res <= 1e-10
        sel, nq1, nq2 = sel[good], nq1[good], nq2[good]
        nE, nt, ngam = slot_signs(robot, tg, idx[sel], nq1, nq2)
        k = int(exact.sum())
        idx, q1, q2, E_rel, t, gam, exact = (
            np.concatenate([x[:k], y, x[k:]])
            for x, y in (
                (idx, idx[sel]), (q1, nq1), (q2, nq2), (E_rel, nE),
                (t, nt), (gam, ngam),
                (exact, np.ones(sel.size, dtype=bool)),
            )
        )
    return idx, q1, q2, E_rel, t, gam, exact


def _replace_roots(
    idx: np.ndarray,
    q1: np.ndarray,
    q2: np.ndarray,
    special: np.ndarray,
    add_i: list[np.ndarray],
    add_q1: list[np.ndarray],
    add_q2: list[np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The roots of poses not marked ``special`` (n,), then the added (pose, q1, q2) rows."""
    if not add_i:
        return idx, q1, q2
    keep = ~special[idx]
    return (
        np.concatenate([idx[keep], *add_i]),
        np.concatenate([q1[keep], *add_q1]),
        np.concatenate([q2[keep], *add_q2]),
    )
