"""HIIKA level 2: the 1-D search over joint 1 in which joints 2-6 follow analytically.

For a given q1 the elbow point is E = O + R1(q1) R2(q2) p (p = E0 - O). The wrist distance
|E - W| = d5 is linear in (cos q2, sin q2):  A cos q2 + B sin q2 = k - a,  with a, A, B affine in
(cos q1, sin q1). It has two q2 branches (sigma = +-1), real where
D(q1) = A^2 + B^2 - (k - a)^2 >= 0.
The remaining condition, axis 5 at its fixed angle to axis 6, is the signed residual

    g(q1) = ((E - W) . z6 - c56) / d5,

a root of which is an exact solution (the paper's eqs. (3)-(7) in general form). Inside a domain
interval [l, r] the two branches meet at square-root branch points; the substitution
q1 = l + (r - l)(1 - cos u) / 2 with sigma = sign(sin u) turns the pair into one smooth periodic
loop in u. The search over these loops is compiled, one pose at a time (:mod:`hiika.roots`).

This module holds the functions themselves, vectorised over poses (:class:`Coeffs`,
:func:`domain`, :func:`branch`, used by the paper's Algorithm 1 too), and a vectorised scan of
periodic functions with the same local-extremum check and Illinois polish
(:func:`_periodic_roots`), for the one special case that searches another function: an elbow
point on axis 1, where the roots of the other q2 branch are wanted
(:func:`hiika.hiika._shoulder_singular`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .core import Targets
from .kinematics import cos_sin
from .robot import Robot
from .subproblems import cross, dot3

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Coeffs:
    """Affine-in-(cos q1, sin q1) coefficients of n poses, stored as one array.

    Attributes:
        M: Rows (X0, Xc, Xs) of a, A, B, az, Az, Bz, then k and K = -(w . z) - c56: shape
            (20, n), so that gathering the poses of a bracket set is a single ``take`` and every
            row stays contiguous.
        d5: The wrist link length [m].
    """

    M: FloatArray
    d5: float

    a = property(lambda self: self.M[0:3])
    A = property(lambda self: self.M[3:6])
    B = property(lambda self: self.M[6:9])
    az = property(lambda self: self.M[9:12])
    Az = property(lambda self: self.M[12:15])
    Bz = property(lambda self: self.M[15:18])
    k = property(lambda self: self.M[18])
    K = property(lambda self: self.M[19])

    def take(self, idx: NDArray[np.int64]) -> Coeffs:
        """The coefficients of poses ``idx`` (gathered once, then broadcast)."""
        return Coeffs(np.take(self.M, idx, axis=1), self.d5)


def coefficients(robot: Robot, tg: Targets) -> Coeffs:
    """Coefficients of the level-2 functions for every pose of the batch."""
    g = robot.geometry
    h1, h2 = g.axis_dirs[0], g.axis_dirs[1]
    p = g.elbow - g.shoulder
    m_a = (p @ h2) * h2
    ms = (m_a, p - m_a, cross(h2, p))
    w, z = tg.w, tg.z
    M = np.empty((20, w.shape[0]))

    def affine(row: int, v: FloatArray, m: FloatArray) -> None:
        x0 = (m @ h1) * (v @ h1)
        M[row] = x0
        M[row + 1] = v @ m - x0
        M[row + 2] = -(v @ cross(m, h1))

    for j, m in enumerate(ms):
        affine(3 * j, w, m)
        affine(9 + 3 * j, z, m)
    M[18] = 0.5 * (g.d3**2 + dot3(w, w) - g.d5**2)
    M[19] = -dot3(w, z) - g.c56
    return Coeffs(M, g.d5)


def _trig(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """cos x, sin x: on a scan grid (2-D) the fast :func:`cos_sin`, which only places brackets;
    for roots and brackets np.cos and np.sin, whose exact rounding the results were tuned on
    (near two singular sets at once a root moves with the last bit of q1)."""
    return cos_sin(x) if x.ndim == 2 else (np.cos(x), np.sin(x))


def _ev(X: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """X0 + Xc cos q1 + Xs sin q1 for rows X (3, k) and angles (k,) or (k, G)."""
    if c.ndim == 2:
        return X[0, :, None] + X[1, :, None] * c + X[2, :, None] * s
    return X[0] + X[1] * c + X[2] * s


def _col(x: FloatArray, like: FloatArray) -> FloatArray:
    return x[:, None] if like.ndim == 2 else x


def _ev_rows(M: FloatArray, m: int, c: FloatArray, s: FloatArray) -> FloatArray:
    """:func:`_ev` of the first ``m`` coefficient triples of M (20, k) at once, (m, k[, G]).

    Three whole-block operations instead of four per triple; the same arithmetic per element
    ((X0 + Xc c) + Xs s, addition being commutative), so the same rounding.
    """
    X = M[: 3 * m].reshape(m, 3, -1)
    if c.ndim == 2:
        X = X[..., None]
    out = X[:, 1] * c
    out += X[:, 0]
    out += X[:, 2] * s
    return out


def domain(cf: Coeffs, q1: FloatArray) -> FloatArray:
    """D(q1) = A^2 + B^2 - (k - a)^2 for gathered coefficients (k rows) at q1 (k,) or (k, G)."""
    c, s = _trig(q1)
    a, A, B = _ev_rows(cf.M, 3, c, s)
    km = _col(cf.k, c) - a
    return A * A + B * B - km * km


def branch(
    cf: Coeffs, q1: FloatArray, sigma: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(cos q2, sin q2, g) on branch ``sigma`` for gathered coefficients at q1 (same shape)."""
    c, s = _trig(q1)
    a, A, B, az, Az, Bz = _ev_rows(cf.M, 6, c, s)
    km = _col(cf.k, c) - a
    rho2 = A * A + B * B
    root = rho2 - km * km
    np.maximum(root, 0.0, out=root)
    np.sqrt(root, out=root)
    root *= sigma
    rho2[~(rho2 > 0)] = 1.0
    inv = np.divide(1.0, rho2, out=rho2)
    c2 = A * km - B * root
    c2 *= inv
    s2 = B * km + A * root
    s2 *= inv
    az += _col(cf.K, c)
    az += Az * c2
    az += Bz * s2
    az /= cf.d5
    return c2, s2, az


def _illinois(fam, lo: FloatArray, hi: FloatArray, iters: int = 12) -> FloatArray:
    """Vectorised Illinois (modified regula falsi) on sign-changing brackets [lo, hi].

    Args:
        fam: ``fam(rows)`` returns the function of those brackets' rows.
        lo, hi: Brackets, (k,).
        iters: Illinois steps; brackets still open after them are finished by bisection.

    Superlinear on the smooth loop functions, and each step stays inside its bracket. Brackets
    that have converged (a step below 1e-15 rad) are frozen; the active set is compacted (its
    functions gathered again) only once a quarter of it has converged, which saves most of the
    gathers and changes no bracket's iterates. Returns the roots, (k,).
    """
    x = 0.5 * (lo + hi)
    act = np.arange(lo.size)
    a, b = lo.copy(), hi.copy()
    f = fam(act)
    fa, fb = f(a), f(b)
    # Which end the previous step replaced (None before the first step): the end that stays
    # twice in a row has its value halved (the Illinois rule). a <= b throughout, since every
    # new point lies in [a, b].
    prev: NDArray[np.bool_] | None = None
    xa = np.where(np.abs(fa) < np.abs(fb), a, b)
    xl = x.copy()  # the latest iterate of each active bracket
    live = np.ones(a.shape, dtype=bool)
    for _ in range(iters):
        mid = a + b
        mid *= 0.5
        den = fb - fa
        den[den == 0] = np.nan  # no secant: bisect (NaN fails the bracket test below)
        xn = (a * fb - b * fa) / den
        # A zero denominator (inf or NaN) or a step outside the bracket: bisect instead.
        xn = np.where((xn > a) & (xn < b), xn, mid)
        fx = f(xn)
        with_a = np.signbit(fx) == np.signbit(fa)
        if prev is None:
            fb = np.where(with_a, fb, fx)
            fa = np.where(with_a, fx, fa)
        else:
            fb = np.where(with_a, np.where(prev, 0.5 * fb, fb), fx)
            fa = np.where(with_a, fx, np.where(prev, fa, 0.5 * fa))
        a = np.where(with_a, xn, a)
        b = np.where(with_a, b, xn)
        prev = with_a
        tol = np.abs(xn)
        tol += 1.0
        tol *= 1e-15
        done = (np.abs(xn - xa) <= tol) | (fx == 0) | (np.abs(b - a) <= tol)
        xa = xn
        xl = np.where(live, xn, xl)
        live &= ~done
        n_live = np.count_nonzero(live)
        if n_live == 0:
            x[act] = xl
            return x
        if n_live <= 0.75 * live.size:
            x[act] = xl
            keep = np.flatnonzero(live)
            act, a, b, fa, fb, prev, xa, xl = (  # type: ignore[assignment]
                v.take(keep) for v in (act, a, b, fa, fb, prev, xa, xl)
            )
            live = np.ones(act.shape, dtype=bool)
            f = fam(act)
    x[act] = xl
    if not live.all():
        act, a, b, fa, fb = (v[live] for v in (act, a, b, fa, fb))  # type: ignore[assignment]
        f = fam(act)
    # The few slow brackets: bisection, which halves them every step whatever the shape, in
    # lock step until every bracket is closed. A closed bracket that no step can change any more
    # (its midpoint is an end, on the side whose sign it has) is set aside, which changes
    # nothing.
    for _ in range(60):
        mid = 0.5 * (a + b)
        fm = f(mid)
        left = np.signbit(fm) == np.signbit(fa)
        a, fa = np.where(left, mid, a), np.where(left, fm, fa)
        b, fb = np.where(left, b, mid), np.where(left, fb, fm)
        closed = np.abs(b - a) <= 1e-15 * (1.0 + np.abs(a))
        if np.all(closed):
            break
        mid = 0.5 * (a + b)
        still = closed & ((mid == a) | ((mid == b) & (np.signbit(fb) != np.signbit(fa))))
        if still.any():
            x[act[still]] = mid[still]
            keep = np.flatnonzero(~still)
            act, a, b, fa, fb = (v.take(keep) for v in (act, a, b, fa, fb))  # type: ignore[assignment]
            f = fam(act)
    x[act] = 0.5 * (a + b)
    return x


def _golden(f, lo: FloatArray, hi: FloatArray, iters: int = 30) -> tuple[FloatArray, FloatArray]:
    """Vectorised golden-section minimisation of f on [lo, hi]; returns (x*, f(x*))."""
    r = 0.5 * (np.sqrt(5.0) - 1.0)
    a, b = lo.copy(), hi.copy()
    x1, x2 = b - r * (b - a), a + r * (b - a)
    f1, f2 = f(x1), f(x2)
    for _ in range(iters):
        left = f1 < f2  # the minimum lies in [a, x2]
        b = np.where(left, x2, b)
        a = np.where(left, a, x1)
        n1 = np.where(left, b - r * (b - a), x2)
        n2 = np.where(left, x1, a + r * (b - a))
        fnew = f(np.where(left, n1, n2))
        f1, f2 = np.where(left, fnew, f2), np.where(left, f1, fnew)
        x1, x2 = n1, n2
    x = np.where(f1 < f2, x1, x2)
    return x, np.minimum(f1, f2)


#: Rows of a scan grid evaluated at once (about 12k values per temporary at 24 samples a row).
_SCAN_ROWS = 512


def _periodic_roots(
    fam,
    n_rows: int,
    anchor: FloatArray,
    grid: int,
    double_tol: float,
    iters: int = 12,
) -> tuple[NDArray[np.int64], FloatArray, NDArray[np.bool_]]:
    """All roots of n periodic functions on [anchor, anchor + 2 pi).

    Args:
        fam: ``fam(rows)`` returns a function of x, shape (len(rows),) or (len(rows), G), that
            evaluates those rows' functions.
        n_rows: Number of functions.
        anchor: Where each row's grid starts, (n_rows,).
        grid: Samples per period.
        double_tol: |f| at a refined extremum below which it counts as a double root.
        iters: Iteration limit of the bracket polish.
    Returns:
        ``(rows, x, double)``: flat arrays of the roots found and whether each is a double root.
    """
    step = TWO_PI / grid
    x = anchor[:, None] + step * np.arange(grid)
    # The scan in chunks of rows, so that its temporaries stay in the CPU caches (the same values;
    # twice as fast on a block of 1024 poses).
    if n_rows <= _SCAN_ROWS:
        F = fam(np.arange(n_rows))(x)
    else:
        F = np.empty(x.shape)
        for r0 in range(0, n_rows, _SCAN_ROWS):
            r1 = min(r0 + _SCAN_ROWS, n_rows)
            F[r0:r1] = fam(np.arange(r0, r1))(x[r0:r1])
    Fn = np.concatenate((F[:, 1:], F[:, :1]), axis=1)  # np.roll(F, -1, axis=1)
    change = np.signbit(F) != np.signbit(Fn)
    r_i, c_i = np.nonzero(change)
    lo, hi = x[r_i, c_i], x[r_i, c_i] + step
    # Local minima of |f| between same-signed neighbours: refine the extremum; if it crosses zero
    # the cell pair holds a close pair of roots (split it), if it touches zero, a double root.
    Fp = np.concatenate((F[:, -1:], F[:, :-1]), axis=1)  # np.roll(F, 1, axis=1)
    aF = np.abs(F)
    ext = (aF <= np.abs(Fp)) & (aF <= np.abs(Fn)) & ~change & (np.signbit(Fp) == np.signbit(F))
    # Every sampled local minimum of |f| is refined: near a branch point or a shoulder
    # singularity a dip through zero can be much narrower than the grid and hide below a plateau,
    # so no shape assumption (parabola, V) is safe.
    e_r, e_c = np.nonzero(ext)
    d_rows, d_x = np.empty(0, dtype=np.int64), np.empty(0)
    if e_r.size:
        sgn = np.where(np.signbit(F[e_r, e_c]), -1.0, 1.0)
        a, b = x[e_r, e_c] - step, x[e_r, e_c] + step
        fe = fam(e_r)
        xs, fs = _golden(lambda t: sgn * fe(t), a, b)
        split = fs < 0
        dbl = ~split & (fs <= double_tol)
        lo = np.concatenate([lo, a[split], xs[split]])
        hi = np.concatenate([hi, xs[split], b[split]])
        r_i = np.concatenate([r_i, e_r[split], e_r[split]])
        d_rows, d_x = e_r[dbl], xs[dbl]
    if r_i.size:
        rr = r_i
        roots = _illinois(lambda sub: fam(rr[sub]), lo, hi, iters)
    else:
        roots = np.empty(0)
    rows_out = np.concatenate([r_i, d_rows])
    x_out = np.concatenate([roots, d_x])
    double = np.concatenate([np.zeros(r_i.size, dtype=bool), np.ones(d_rows.size, dtype=bool)])
    return rows_out, x_out, double
