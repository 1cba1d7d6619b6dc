"""HIIKA level 2, the search: every root of g over the joint-1 circle, one pose at a time.

The functions are those of :mod:`hiika.level2` (see its docstring: the residual g, the domain D
of the two q2 branches, the loops). The branch points are the roots of D(q1); each interval
where D >= 0 (or the whole circle, twice) becomes a smooth periodic loop in u; each loop is
scanned on a grid anchored at the level-1 estimate, every sampled local minimum of |f| is
refined by golden section (splitting close root pairs), and every bracket is polished by
Illinois steps with a bisection tail (then a guarded Newton step on (q1, q2),
:func:`hiika.level2.polish_q12`). Compiled, each pose's search runs in
registers with no per-step array passes, so the scan, the refinement and the polish cost what
their arithmetic costs.

Functions of the search are told apart by a kind code (numba compiles no closures):
``_DOMAIN`` D(q1) / scale, ``_CIRCLE`` g on a whole-circle loop (q1 = lo + u, fixed sigma),
``_INTERVAL`` g on an interval loop (q1 = lo + hs (1 - cos u), sigma = sign(sin u)), ``_OTHER``
g over the circle (q1 = u) on the q2 branch away from an elbow point on axis 1 (par: its q2).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .elementary import atan2, cos_sin, helper, kernel
from .level2 import branch_one, domain_one, domain_slope, other_branch_one

TWO_PI = 2.0 * math.pi
_DOMAIN, _CIRCLE, _INTERVAL, _OTHER = 0, 1, 2, 3
_GOLD = 0.5 * (math.sqrt(5.0) - 1.0)


@helper
def _loop_q1(kind, lo, par, u):
    """q1 and the branch sign at u of a loop (par: hs of an interval, sigma of a circle)."""
    if kind == _CIRCLE:
        return lo + u, par
    cu, su = cos_sin(u)
    return (1.0 - cu) * par + lo, 1.0 if su >= 0.0 else -1.0


@helper
def _f(kind, m, d5, scale, lo, par, x):
    """The search function of the given kind at x."""
    if kind == _DOMAIN:
        return domain_one(m, scale, x)
    if kind == _OTHER:
        return other_branch_one(m, d5, x, par)[2]
    q1, sg = _loop_q1(kind, lo, par, x)
    return branch_one(m, d5, q1, sg)[2]


@helper
def _signbit(x):
    return math.copysign(1.0, x) < 0.0


@helper
def _refine_touch(m, q1, iters):
    """Secant steps on dD/dq1 = 0 from a golden-section estimate of a double root of D."""
    x0, x1 = q1 - 1e-6, q1 + 1e-6
    f0, f1 = domain_slope(m, x0), domain_slope(m, x1)
    for _ in range(iters):
        den = f1 - f0
        x2 = x1 - f1 * (x1 - x0) / den if den != 0 else x1
        if not abs(x2 - q1) < 1e-4:
            x2 = x1
        x0, f0, x1 = x1, f1, x2
        f1 = domain_slope(m, x1)
    return x1


@helper
def _golden(kind, m, d5, scale, lo, par, sgn, a, b, iters):
    """Golden-section minimum of sgn f on [a, b]: (x*, sgn f(x*))."""
    x1, x2 = b - _GOLD * (b - a), a + _GOLD * (b - a)
    f1 = sgn * _f(kind, m, d5, scale, lo, par, x1)
    f2 = sgn * _f(kind, m, d5, scale, lo, par, x2)
    for _ in range(iters):
        if f1 < f2:  # the minimum lies in [a, x2]
            b = x2
            x1, x2 = b - _GOLD * (b - a), x1
            f2 = f1
            f1 = sgn * _f(kind, m, d5, scale, lo, par, x1)
        else:
            a = x1
            x1, x2 = x2, a + _GOLD * (b - a)
            f1 = f2
            f2 = sgn * _f(kind, m, d5, scale, lo, par, x2)
    x = x1 if f1 < f2 else x2
    fmin = f1 if (f1 != f1 or not f2 < f1) and f2 == f2 else f2
    return x, fmin


@helper
def _illinois(kind, m, d5, scale, lo, par, a, b, iters):
    """Illinois (modified regula falsi) on a sign-changing bracket [a, b], then bisection."""
    fa = _f(kind, m, d5, scale, lo, par, a)
    fb = _f(kind, m, d5, scale, lo, par, b)
    xa = a if abs(fa) < abs(fb) else b
    prev = -1  # which end the previous step replaced: -1 none, 1 a, 0 b
    for _ in range(iters):
        mid = (a + b) * 0.5
        den = fb - fa
        xn = (a * fb - b * fa) / den if den != 0 else math.nan
        if not (xn > a and xn < b):
            xn = mid
        fx = _f(kind, m, d5, scale, lo, par, xn)
        if _signbit(fx) == _signbit(fa):
            if prev == 1:
                fb = 0.5 * fb
            fa, a = fx, xn
            prev = 1
        else:
            if prev == 0:
                fa = 0.5 * fa
            fb, b = fx, xn
            prev = 0
        tol = (abs(xn) + 1.0) * 1e-15
        if abs(xn - xa) <= tol or fx == 0 or abs(b - a) <= tol:
            return xn
        xa = xn
    # The slow brackets: bisection, which halves them every step whatever the shape.
    for _ in range(60):
        mid = 0.5 * (a + b)
        fm = _f(kind, m, d5, scale, lo, par, mid)
        if _signbit(fm) == _signbit(fa):
            a, fa = mid, fm
        else:
            b = mid
        if abs(b - a) <= 1e-15 * (1.0 + abs(a)):
            break
    return 0.5 * (a + b)


@helper
def _periodic_roots(kind, m, d5, scale, lo, par, anchor, grid, double_tol, iters, refine,
                    F, out_x, out_dbl, start):
    """All roots of one periodic function on [anchor, anchor + 2 pi), appended to ``out_x``.

    Roots go first (sign changes of the grid in order, then the halves of split extrema), then
    double roots (refined extrema that touch zero), from index ``start``; ``out_dbl`` marks the
    doubles. ``F`` is a scratch array of ``grid`` values. Returns the new end index, or -1 when
    ``out_x`` is full.
    """
    step = TWO_PI / grid
    for j in range(grid):
        F[j] = _f(kind, m, d5, scale, lo, par, anchor + step * j)
    cap = out_x.shape[0]
    n = start
    for j in range(grid):
        x = anchor + step * j
        if _signbit(F[j]) != _signbit(F[(j + 1) % grid]):
            if n >= cap:
                return -1
            out_x[n] = _illinois(kind, m, d5, scale, lo, par, x, x + step, iters)
            out_dbl[n] = False
            n += 1
    # Local minima of |f| between same-signed neighbours: refine; a crossing splits the cell
    # pair into two brackets, a touch within double_tol is a double root.
    n_dbl = 0
    for j in range(grid):
        fj, fp, fn = F[j], F[(j - 1) % grid], F[(j + 1) % grid]
        if not (abs(fj) <= abs(fp) and abs(fj) <= abs(fn) and _signbit(fn) == _signbit(fj)
                and _signbit(fp) == _signbit(fj)):
            continue
        x = anchor + step * j
        sgn = -1.0 if _signbit(fj) else 1.0
        a, b = x - step, x + step
        xs, fs = _golden(kind, m, d5, scale, lo, par, sgn, a, b, 30)
        if refine:
            xr = _refine_touch(m, xs, 8)
            fr = sgn * domain_one(m, scale, xr)
            if fr < fs and xr > a and xr < b:
                xs, fs = xr, fr
        if fs < 0:
            if n + 2 > cap:
                return -1
            out_x[n] = _illinois(kind, m, d5, scale, lo, par, a, xs, iters)
            out_x[n + 1] = _illinois(kind, m, d5, scale, lo, par, xs, b, iters)
            out_dbl[n] = False
            out_dbl[n + 1] = False
            n += 2
        elif fs <= double_tol:
            # Kept aside at the end of the buffer until the simple roots are all in.
            n_dbl += 1
            if n + n_dbl > cap:
                return -1
            out_x[cap - n_dbl] = xs
    for t in range(n_dbl):
        out_x[n + t] = out_x[cap - 1 - t]
        out_dbl[n + t] = True
    return n + n_dbl


@helper
def scratch(grid, domain_grid):
    """Scratch arrays of :func:`pose_roots` for scans of the given sizes."""
    cap = 4 * max(grid, domain_grid) + 8
    return (np.empty(max(grid, domain_grid)), np.empty(cap), np.empty(cap, dtype=np.bool_),
            np.empty(cap), np.empty((4, cap)), np.empty((4, cap), dtype=np.bool_),
            np.empty((4, 3)), np.empty(4, dtype=np.int64), np.empty(4),
            np.zeros(4, dtype=np.int64))


@helper
def _loops(m, scale, anc, xb, dbl, nb, srt, loops):
    """The loops of one pose from its branch points xb[:nb] (doubles marked in ``dbl``).

    Rows of ``loops`` (4, 3) get (lo, hi, sigma): the whole circle from ``anc`` twice with
    sigma = +-1 where D > 0 everywhere, else each interval where D >= 0 with sigma NaN (an
    interval loop). ``srt`` is scratch. Returns the number of loops.
    """
    ns = 0
    for j in range(nb):
        if not dbl[j]:
            srt[ns] = xb[j]
            ns += 1
    srt[:ns].sort()
    nl = 0
    if ns == 0 and domain_one(m, scale, anc) > 0:
        loops[0, 0], loops[0, 1], loops[0, 2] = anc, anc + TWO_PI, 1.0
        loops[1, 0], loops[1, 1], loops[1, 2] = anc, anc + TWO_PI, -1.0
        nl = 2
    elif ns == 2 or ns == 4:
        first_pos = domain_one(m, scale, 0.5 * (srt[0] + srt[1])) > 0
        for j in range(0, ns, 2):
            lo_ = srt[j] if first_pos else srt[(j + 1) % ns]
            hi_ = srt[j + 1] if first_pos else srt[(j + 2) % ns]
            if hi_ < lo_:
                hi_ += TWO_PI
            loops[nl, 0], loops[nl, 1], loops[nl, 2] = lo_, hi_, math.nan
            nl += 1
    return nl


@helper
def pose_roots(m, d5, anc, grid, domain_grid, iters, out_q1, out_q2, S):
    """Every root of g over the joint-1 circle for one pose, into ``out_q1``, ``out_q2``.

    Args:
        m: The pose's level-2 coefficients (20,) (a column of :class:`hiika.level2.Coeffs`).
        d5: Wrist link length [m].
        anc: Where the scans start (the first estimate of q1) [rad].
        grid, domain_grid: Samples per loop of g and of D.
        iters: Illinois steps before the bisection tail.
        out_q1, out_q2: Output (capacity,) [rad].
        S: :func:`scratch` arrays.

    Returns:
        ``(count, over)``: roots written, and whether there were more than the capacity.
    """
    F, xb, dbl, srt, xl, dl, loops, kinds, pars, nroot = S
    scale = max(m[18] * m[18], 1e-300)
    # 1. Branch points: the roots of D (at most 4 simple ones), sorted.
    nb = _periodic_roots(_DOMAIN, m, d5, scale, 0.0, 0.0, anc, domain_grid, 1e-15, iters,
                         True, F, xb, dbl, 0)
    if nb < 0:
        return 0, True
    # 2. Loops: the whole circle twice (sigma = +-1), or the intervals where D >= 0.
    nl = _loops(m, scale, anc, xb, dbl, nb, srt, loops)
    # 3. Roots of g on each loop; listed as the simple roots of every loop, then doubles.
    over = False
    for li in range(nl):
        lo_, hi_, sg = loops[li, 0], loops[li, 1], loops[li, 2]
        if sg == sg:
            kind, par, u0 = _CIRCLE, sg, 0.0
        else:
            kind, par = _INTERVAL, (hi_ - lo_) * 0.5
            frac = min(max((anc - lo_) / (hi_ - lo_ if hi_ > lo_ else 1.0), 0.0), 1.0)
            u0 = math.acos(min(max(1.0 - 2.0 * frac, -1.0), 1.0))
        kinds[li], pars[li] = kind, par
        nr = _periodic_roots(kind, m, d5, scale, lo_, par, u0, grid, 1e-6, iters,
                             False, F, xl[li], dl[li], 0)
        if nr < 0:
            over = True
            break
        nroot[li] = nr
    k = 0
    for pass_dbl in range(2 if not over else 0):
        for li in range(nl):
            for j in range(nroot[li]):
                if dl[li, j] != (pass_dbl == 1):
                    continue
                if k >= out_q1.shape[0]:
                    over = True
                    break
                q1, sgn = _loop_q1(kinds[li], loops[li, 0], pars[li], xl[li, j])
                c2, s2, _ = branch_one(m, d5, q1, sgn)
                out_q1[k], out_q2[k] = q1, atan2(s2, c2)
                k += 1
    # 4. A double root of D only touches zero: the single q1 there may be a solution (the
    # wrist at full stretch makes the elbow circle a point); Newton and FK decide.
    for j in range(nb):
        if over or not dbl[j]:
            continue
        qt = _refine_touch(m, xb[j], 8)
        c2, s2, gt = branch_one(m, d5, qt, 0.0)
        if abs(gt) <= 1e-5:
            if k >= out_q1.shape[0]:
                over = True
                break
            out_q1[k], out_q2[k] = qt, atan2(s2, c2)
            k += 1
    return k, over


@kernel
def find_roots_compiled(M, d5, anchor, grid, domain_grid, iters, max_roots):
    """Every root of g over the joint-1 circle for each pose (see the module docstring).

    Args:
        M: Level-2 coefficients (20, n) (see :class:`hiika.level2.Coeffs`).
        d5: Wrist link length [m].
        anchor: Where each pose's scans start (its first estimate of q1), (n,) [rad].
        grid, domain_grid: Samples per loop of g and of D.
        iters: Illinois steps before the bisection tail.
        max_roots: Capacity per pose.

    Returns:
        ``(count, q1, q2, full)``: roots per pose (n,), q1 and q2 of each (n, max_roots) [rad],
        and whether a pose had more roots than the capacity (its list is then incomplete).
    """
    n = M.shape[1]
    count = np.zeros(n, dtype=np.int64)
    q1s = np.empty((n, max_roots))
    q2s = np.empty((n, max_roots))
    full = np.zeros(n, dtype=np.bool_)
    m = np.empty(20)
    S = scratch(grid, domain_grid)
    for i in range(n):
        for r in range(20):
            m[r] = M[r, i]
        count[i], full[i] = pose_roots(m, d5, anchor[i], grid, domain_grid, iters, q1s[i],
                                       q2s[i], S)
    return count, q1s, q2s, full


@kernel
def other_branch_roots(M, d5, q2_axis, grid, iters):
    """Every root of g on the q2 branch away from an elbow point on axis 1, per pose.

    For poses with an elbow point on axis 1 at q2 = ``q2_axis`` [rad], where every q1 solves the
    level-2 equation on one branch: the roots of g on the other branch, over the joint-1 circle
    from q1 = 0, as :func:`pose_roots` finds the roots of one loop (double roots included).

    Args:
        M: Level-2 coefficients (20, n) (see :class:`hiika.level2.Coeffs`).
        d5: Wrist link length [m].
        q2_axis: q2 of the elbow point on axis 1 [rad].
        grid: Samples of the circle; iters: Illinois steps before the bisection tail.

    Returns:
        ``(count, q1, q2)``: roots per pose (n,), their q1 and the other branch's q2 (n, cap).
    """
    n = M.shape[1]
    F, x, dbl = scratch(grid, grid)[:3]
    cap = x.shape[0]
    count = np.zeros(n, dtype=np.int64)
    q1s = np.empty((n, cap))
    q2s = np.empty((n, cap))
    m = np.empty(20)
    for i in range(n):
        for r in range(20):
            m[r] = M[r, i]
        k = _periodic_roots(_OTHER, m, d5, 1.0, 0.0, q2_axis, 0.0, grid, 1e-13, iters, False,
                            F, x, dbl, 0)
        # A loop has at most one sign change per cell and two roots per sampled extremum: the
        # buffer of scratch() holds them all.
        assert k >= 0
        for j in range(k):
            c2, s2, _ = other_branch_one(m, d5, x[j], q2_axis)
            q1s[i, j], q2s[i, j] = x[j], atan2(s2, c2)
        count[i] = k
    return count, q1s, q2s


#: Root capacity per pose of the compiled search (a generic pose has 4 roots); a pose with more
#: is searched again with room for every root the scans can give (:func:`_most_roots`).
MAX_ROOTS = 32


def _most_roots(grid: int, domain_grid: int) -> int:
    """A bound on the roots of one pose: two loops, each with at most one sign change per grid
    cell and two roots per sampled extremum (3 per cell, within :func:`scratch`'s buffers),
    and at most 4 touch points of D."""
    return 2 * 3 * max(grid, domain_grid) + 4


def find_roots_fast(
    M: NDArray[np.float64], d5: float, anchor: NDArray[np.float64], grid: int,
    domain_grid: int = 24, iters: int = 12,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Every root of g for each pose, as flat arrays ``(idx, q1, q2)`` (k,) pose by pose.

    Args:
        M: Level-2 coefficients (20, n) (see :class:`hiika.level2.Coeffs`).
        d5: Wrist link length [m].
        anchor: Where each pose's scans start, (n,) [rad].
        grid, domain_grid, iters: See :func:`find_roots_compiled`.
    """
    M = np.ascontiguousarray(M)
    anchor = np.ascontiguousarray(anchor, dtype=np.float64)
    count, q1s, q2s, full = find_roots_compiled(
        M, float(d5), anchor, int(grid), int(domain_grid), int(iters), MAX_ROOTS)
    mask = np.arange(MAX_ROOTS) < count[:, None]
    idx, q1, q2 = np.nonzero(mask)[0], q1s[mask], q2s[mask]
    if full.any():  # rare: more roots than the usual capacity
        rows = np.nonzero(full)[0]
        cap = _most_roots(grid, domain_grid)
        c2, a2, b2, full2 = find_roots_compiled(
            np.ascontiguousarray(M[:, rows]), float(d5), anchor[rows], int(grid),
            int(domain_grid), int(iters), cap)
        assert not full2.any(), "the bound on the roots of a pose does not hold"
        m2 = np.arange(cap) < c2[:, None]
        keep = ~full[idx]
        idx = np.concatenate([idx[keep], rows[np.nonzero(m2)[0]]])
        q1 = np.concatenate([q1[keep], a2[m2]])
        q2 = np.concatenate([q2[keep], b2[m2]])
    return idx, q1, q2
