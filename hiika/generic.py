"""HIIKA for generic poses in one compiled pass: both levels, the polish, the slots, the check.

:func:`hiika.hiika.solve_hiika` is the general path: vectorised over a batch, with the special
cases of the search (an elbow point on axis 1, the wrist at full stretch, roots found twice or a
partner lost to rounding). Most poses meet none of them, and for those this kernel does the same
work one pose at a time: level 1 (the constrained reaching of :mod:`hiika.fabrik`, both starts),
the level-2 coefficients and search (:func:`hiika.roots.pose_roots`), the Newton polish of
(q1, q2) (:func:`hiika.core.polish_q12`), the slot bits, joints 3-6, the limits and the FK check.
A pose is generic when the search gives exactly 4 roots, each exact after the polish and each
filling its own (elbow point, shoulder flip) pair, with no singular flag and all 8 slots meeting
the bounds; any other pose is returned as special, for the general path.

"""

from __future__ import annotations

import math

import numpy as np

from .fabrik import reach
from .kernels import _complete_one, _rot, _sp2, compiled, fill_slots, pose_frame
from .roots import pose_roots, scratch

_kernel = compiled()
_helper = compiled(inline=True)


@_helper
def _elbow(hs, ax, pel, c1, s1, c2, s2):
    """E - O = R1 R2 (E0 - O)."""
    b0, b1, b2 = _rot(hs, ax, 1, c2, s2, pel[0], pel[1], pel[2])
    return _rot(hs, ax, 0, c1, s1, b0, b1, b2)


@_helper
def _polish(hs, ax, pel, w, z, k, kz, q1, q2, tol):
    """Guarded Newton steps on (q1, q2) for E . w = k, E . z = kz (see core.polish_q12).

    Returns ``(q1, q2, |residual|)``.
    """
    E0, E1, E2 = _elbow(hs, ax, pel, math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2))
    f1 = E0 * w[0] + E1 * w[1] + E2 * w[2] - k
    f2 = E0 * z[0] + E1 * z[1] + E2 * z[2] - kz
    fn = math.hypot(f1, f2)
    for _ in range(3):
        if not fn > tol:
            break
        c1, s1 = math.cos(q1), math.sin(q1)
        h0 = hs[0]
        d10 = h0[1] * E2 - h0[2] * E1
        d11 = h0[2] * E0 - h0[0] * E2
        d12 = h0[0] * E1 - h0[1] * E0
        a0, a1, a2 = _rot(hs, ax, 0, c1, s1, hs[1, 0], hs[1, 1], hs[1, 2])
        d20 = a1 * E2 - a2 * E1
        d21 = a2 * E0 - a0 * E2
        d22 = a0 * E1 - a1 * E0
        j11 = d10 * w[0] + d11 * w[1] + d12 * w[2]
        j12 = d20 * w[0] + d21 * w[1] + d22 * w[2]
        j21 = d10 * z[0] + d11 * z[1] + d12 * z[2]
        j22 = d20 * z[0] + d21 * z[1] + d22 * z[2]
        det = j11 * j22 - j12 * j21
        if not abs(det) > 1e-300:
            break
        dq1 = (j22 * f1 - j12 * f2) / det
        dq2 = (j11 * f2 - j21 * f1) / det
        if not (abs(dq1) < 1e-5 and abs(dq2) < 1e-5):
            break  # only the last digits: the root is already located
        n1, n2 = q1 - dq1, q2 - dq2
        F0, F1, F2 = _elbow(hs, ax, pel, math.cos(n1), math.sin(n1), math.cos(n2), math.sin(n2))
        g1 = F0 * w[0] + F1 * w[1] + F2 * w[2] - k
        g2 = F0 * z[0] + F1 * z[1] + F2 * z[2] - kz
        gn = math.hypot(g1, g2)
        if not gn < fn:
            break
        q1, q2, E0, E1, E2, f1, f2, fn = n1, n2, F0, F1, F2, g1, g2, gn
    return q1, q2, fn


@_kernel
def hiika_generic(h, hs, ax, O, E0, p45, ua, ub, vs, d3, d5, c56, singular_tol, wrist6, z6,
                  Tbi, Bi, a, ca, sa, d, off, b, BRt, lo, hi, pos_tol, ori_tol,
                  E_start, q1_start, radial, half, delta, tau, cm, cmh, cmx,
                  grid, domain_grid, iters, T, seed, has_seed, q, within, dp, dr, est):
    """HIIKA for the generic poses of a batch (see the module docstring).

    Args:
        h ... ori_tol: As :func:`hiika.kernels.analytic_generic`.
        E_start: Level 1's start elbow points (2, 3) [m], joint 1 at ``q1_start`` (2,) [rad].
        radial, half, delta, tau: Level 1's circle radius [m], cone half-angle [rad], stop
            distance [m] and iteration limit.
        cm, cmh, cmx: The level-2 coefficient vectors m_j (3, 3), m_j . h1 (3,), m_j x h1 (3, 3)
            (see :func:`hiika.search.coefficients`).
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
            _sp2(hs, ax, 0, 1, pel, e0 - O[0], e1 - O[1], e2 - O[2], q12, cs12, 0)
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
            rq1[j], rq2[j], fn = _polish(hs, ax, pel, w, z, kk, kz, rq1[j], rq2[j], tol)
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
            e0, e1, e2 = _elbow(hs, ax, pel, c1, s1, c2, s2)
            t = e0 * ld[0] + e1 * ld[1] + e2 * ld[2]
            b0, b1, b2 = _rot(hs, ax, 1, c2, s2, pel[0], pel[1], pel[2])
            gam = b0 * n01[0] + b1 * n01[1] + b2 * n01[2]  # see core.shoulder_gamma
            key = 2 * (1 if t < 0 else 0) + (1 if gam < 0 else 0)
            if used & (1 << key):
                bad = True
                break
            used |= 1 << key
            ok, f = _complete_one(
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
