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
loop in u, which is scanned on a grid anchored at the level-1 estimate, with a local-extremum
check that splits close root pairs, and every bracket is polished by Illinois steps to machine
precision (then a guarded Newton step on (q1, q2) in :func:`hiika.core.polish_q12`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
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


def domain_slope(cf: Coeffs, q1: FloatArray) -> FloatArray:
    """dD/dq1 for gathered coefficients at q1 (k,)."""
    c, s = np.cos(q1), np.sin(q1)
    a, A, B = _ev_rows(cf.M, 3, c, s)
    km = cf.k - a
    X = cf.M[:9].reshape(3, 3, -1)
    da, dA, dB = X[:, 2] * c - X[:, 1] * s  # -Xc s + Xs c, the same rounding
    return 2.0 * (A * dA + B * dB + km * da)


def _refine_touch(cf: Coeffs, q1: FloatArray, iters: int = 8) -> FloatArray:
    """Secant steps on dD/dq1 = 0 from a golden-section estimate of a double root of D.

    Golden section locates the extremum only to ~sqrt(eps); its derivative has a simple root
    there, which secant steps locate to rounding.
    """
    if q1.size <= SCALAR_MAX:
        return np.array([
            _refine_touch_float(m, x, iters) for m, x in zip(cf.M.T.tolist(), q1.tolist(),
                                                            strict=True)
        ], dtype=np.float64)
    x0, x1 = q1 - 1e-6, q1 + 1e-6
    f0, f1 = domain_slope(cf, x0), domain_slope(cf, x1)
    for _ in range(iters):
        den = f1 - f0
        ok = den != 0
        x2 = np.where(ok, x1 - f1 * (x1 - x0) / np.where(ok, den, 1.0), x1)
        x2 = np.where(np.abs(x2 - q1) < 1e-4, x2, x1)  # stay at the touch point
        x0, f0, x1 = x1, f1, x2
        f1 = domain_slope(cf, x1)
    return x1


def _slope_float(m: list[float], q1: float) -> float:
    """:func:`domain_slope` of one pose (coefficient column ``m``) on floats."""
    c, s = math.cos(q1), math.sin(q1)
    a = (m[1] * c + m[0]) + m[2] * s
    A = (m[4] * c + m[3]) + m[5] * s
    B = (m[7] * c + m[6]) + m[8] * s
    km = m[18] - a
    da, dA, dB = m[2] * c - m[1] * s, m[5] * c - m[4] * s, m[8] * c - m[7] * s
    return 2.0 * ((A * dA + B * dB) + km * da)


def _refine_touch_float(m: list[float], q1: float, iters: int) -> float:
    """:func:`_refine_touch` of one pose on floats (the same iterates)."""
    x0, x1 = q1 - 1e-6, q1 + 1e-6
    f0, f1 = _slope_float(m, x0), _slope_float(m, x1)
    for _ in range(iters):
        den = f1 - f0
        x2 = x1 - f1 * (x1 - x0) / den if den != 0 else x1
        if not abs(x2 - q1) < 1e-4:
            x2 = x1
        x0, f0, x1 = x1, f1, x2
        f1 = _slope_float(m, x1)
    return x1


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


def _illinois(fam, lo: FloatArray, hi: FloatArray, iters: int = 12, scalar=None) -> FloatArray:
    """Vectorised Illinois (modified regula falsi) on sign-changing brackets [lo, hi].

    Args:
        fam: ``fam(rows)`` returns the function of those brackets' rows.
        lo, hi: Brackets, (k,).
        iters: Illinois steps; brackets still open after them are finished by bisection.
        scalar: Optional ``scalar(rows)``, those brackets' functions as float functions, for
            the last few brackets of the bisection.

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
    for it in range(iters):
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
        if scalar is not None and n_live <= SCALAR_MAX:
            # The last few brackets go on as floats, from the same state.
            x[act] = xl
            keep = np.flatnonzero(live)
            tail = []
            for j, fn in zip(keep.tolist(), scalar(act[keep]), strict=True):
                xj, ok, aj, bj, faj = _illinois_steps(
                    fn, float(a[j]), float(b[j]), float(fa[j]), float(fb[j]), bool(prev[j]),
                    float(xa[j]), float(xl[j]), iters - 1 - it,
                )
                x[act[j]] = xj
                if not ok:
                    tail.append((int(act[j]), [fn, aj, bj, faj]))
            _bisect_scalar([t[1] for t in tail], 60)
            for i, (_, aj, bj, _) in tail:
                x[i] = 0.5 * (aj + bj)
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
    # nothing; the last few brackets go on as floats (see SCALAR_MAX).
    for step in range(60):
        if scalar is not None and act.size <= SCALAR_MAX:
            items = [
                [fn, a_, b_, fa_]
                for fn, a_, b_, fa_ in zip(scalar(act), a.tolist(), b.tolist(), fa.tolist(),
                                           strict=True)
            ]
            _bisect_scalar(items, 60 - step)
            x[act] = [0.5 * (it[1] + it[2]) for it in items]
            return x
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


def _bisect_scalar(items: list[list], steps: int) -> None:
    """Lock-step bisection of brackets ``[f, a, b, fa]`` (updated in place) on floats, at most
    ``steps`` steps, until every bracket is closed: the tail of :func:`_illinois`."""
    for _ in range(steps):
        closed = True
        for it in items:
            f, a, b, fa = it
            mid = 0.5 * (a + b)
            fm = f(mid)
            if _signbit(fm) == _signbit(fa):
                it[1], it[3] = mid, fm
            else:
                it[2] = mid
            closed = closed and abs(it[2] - it[1]) <= 1e-15 * (1.0 + abs(it[1]))
        if closed:
            return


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


#: Bracket counts up to which the polish runs on Python floats, one bracket at a time: a numpy
#: call on a few elements costs about a microsecond, the same float operation 30 ns. The
#: operations are the vectorised ones in the same order (math.cos and math.sin are the libm
#: functions np.cos and np.sin call), so the iterates are the same.
SCALAR_MAX = 8

ScalarFn = Callable[[float], float]

#: Rows of a scan grid evaluated at once (about 12k values per temporary at 24 samples a row).
_SCAN_ROWS = 512


def _signbit(x: float) -> bool:
    return math.copysign(1.0, x) < 0


def _illinois_steps(
    f: ScalarFn, a: float, b: float, fa: float, fb: float, prev: bool | None, xa: float,
    x: float, iters: int,
) -> tuple[float, bool, float, float, float]:
    """Up to ``iters`` steps of :func:`_illinois` for one bracket on floats, from its state.

    Returns:
        ``(x, done, a, b, fa)``: the latest iterate, whether it converged, the bracket state.
    """
    for _ in range(iters):
        mid = (a + b) * 0.5
        den = fb - fa
        xn = (a * fb - b * fa) / den if den != 0 else math.nan
        if not (xn > a and xn < b):
            xn = mid
        fx = f(xn)
        with_a = _signbit(fx) == _signbit(fa)
        if with_a:
            if prev:
                fb = 0.5 * fb
            fa, a = fx, xn
        else:
            if prev is False:
                fa = 0.5 * fa
            fb, b = fx, xn
        prev = with_a
        tol = (abs(xn) + 1.0) * 1e-15
        x = xn
        if abs(xn - xa) <= tol or fx == 0 or abs(b - a) <= tol:
            return x, True, a, b, fa
        xa = xn
    return x, False, a, b, fa


def _illinois_scalar(fs: list[ScalarFn], lo: FloatArray, hi: FloatArray, iters: int) -> FloatArray:
    """:func:`_illinois` on Python floats for a few brackets (the same iterates)."""
    out: list[float] = []
    tail: list[tuple[int, list]] = []
    for j, (f, a, b) in enumerate(zip(fs, lo.tolist(), hi.tolist(), strict=True)):
        fa, fb = f(a), f(b)
        xa = a if abs(fa) < abs(fb) else b
        x, done, a, b, fa = _illinois_steps(f, a, b, fa, fb, None, xa, 0.5 * (a + b), iters)
        out.append(x)
        if not done:
            tail.append((j, [f, a, b, fa]))
    _bisect_scalar([t[1] for t in tail], 60)
    for j, (_, a, b, _) in tail:
        out[j] = 0.5 * (a + b)
    return np.array(out, dtype=np.float64)


def _golden_scalar(
    fs: list[ScalarFn], lo: FloatArray, hi: FloatArray, iters: int = 30
) -> tuple[FloatArray, FloatArray]:
    """:func:`_golden` on Python floats for a few intervals (the same iterates)."""
    r = 0.5 * (math.sqrt(5.0) - 1.0)
    xs, fmin = [], []
    for f, a, b in zip(fs, lo.tolist(), hi.tolist(), strict=True):
        x1, x2 = b - r * (b - a), a + r * (b - a)
        f1, f2 = f(x1), f(x2)
        for _ in range(iters):
            if f1 < f2:  # the minimum lies in [a, x2]
                b = x2
                x1, x2 = b - r * (b - a), x1
                f1, f2 = f(x1), f1
            else:
                a = x1
                x1, x2 = x2, a + r * (b - a)
                f1, f2 = f2, f(x2)
        xs.append(x1 if f1 < f2 else x2)
        # np.minimum: NaN wins, else the first unless the second is smaller.
        fmin.append(f1 if (f1 != f1 or not f2 < f1) and f2 == f2 else f2)
    return np.array(xs, dtype=np.float64), np.array(fmin, dtype=np.float64)


def _row_floats(M: FloatArray, i: int) -> list[float]:
    return M[:, i].tolist()


def _domain_scalar(m: list[float], scale: float) -> ScalarFn:
    """D(q1) / scale of one pose on floats (coefficient column ``m`` of :class:`Coeffs`)."""
    a0, a1, a2, A0, A1, A2, B0, B1, B2 = m[:9]
    k = m[18]

    def f(q1: float) -> float:
        c, s = math.cos(q1), math.sin(q1)
        a = (a1 * c + a0) + a2 * s
        A = (A1 * c + A0) + A2 * s
        B = (B1 * c + B0) + B2 * s
        km = k - a
        return (A * A + B * B - km * km) / scale

    return f


def _branch_scalar(m: list[float], d5: float, q1: float, sigma: float) -> float:
    """g of :func:`branch` for one pose on floats."""
    return _branch_float(m, d5, q1, sigma)[2]


def _branch_float(
    m: list[float], d5: float, q1: float, sigma: float
) -> tuple[float, float, float]:
    """:func:`branch` for one pose on floats: (cos q2, sin q2, g)."""
    c, s = math.cos(q1), math.sin(q1)
    a = (m[1] * c + m[0]) + m[2] * s
    A = (m[4] * c + m[3]) + m[5] * s
    B = (m[7] * c + m[6]) + m[8] * s
    az = (m[10] * c + m[9]) + m[11] * s
    Az = (m[13] * c + m[12]) + m[14] * s
    Bz = (m[16] * c + m[15]) + m[17] * s
    km = m[18] - a
    rho2 = A * A + B * B
    root = rho2 - km * km
    if not (root >= 0.0 or root != root):  # np.maximum(root, 0.0)
        root = 0.0
    root = math.sqrt(root) * sigma
    if not rho2 > 0:
        rho2 = 1.0
    inv = 1.0 / rho2
    c2 = (A * km - B * root) * inv
    s2 = (B * km + A * root) * inv
    return c2, s2, (((az + m[19]) + Az * c2) + Bz * s2) / d5


def _interval_loop(m: list[float], d5: float, lo: float, hs: float) -> ScalarFn:
    """g(u) on an interval loop, q1 = lo + hs (1 - cos u), sigma = sign(sin u), on floats."""

    def f(u: float) -> float:
        sigma = 1.0 if math.sin(u) >= 0 else -1.0
        return _branch_scalar(m, d5, (1.0 - math.cos(u)) * hs + lo, sigma)

    return f


def _circle_loop(m: list[float], d5: float, lo: float, sigma: float) -> ScalarFn:
    """g(u) on a whole-circle loop, q1 = lo + u on branch sigma, on floats."""

    def f(u: float) -> float:
        return _branch_scalar(m, d5, lo + u, sigma)

    return f


def _scaled(f: ScalarFn, k: float) -> ScalarFn:
    """k f(x)."""
    return lambda x: k * f(x)


def _periodic_roots(
    fam,
    n_rows: int,
    anchor: FloatArray,
    grid: int,
    double_tol: float,
    iters: int = 12,
    refine=None,
    scalar=None,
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
        refine: Optional ``refine(rows, x) -> (x, f)`` that sharpens the golden-section
            extremum (golden section alone locates it only to ~sqrt(eps)).
        scalar: Optional ``scalar(rows)``, the same functions as a list of float functions, for
            the polish of a few brackets (see :data:`SCALAR_MAX`).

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
        if scalar is not None and e_r.size <= SCALAR_MAX:
            fl = [_scaled(f, sg) for f, sg in zip(scalar(e_r), sgn.tolist(), strict=True)]
            xs, fs = _golden_scalar(fl, a, b)
        else:
            fe = fam(e_r)
            xs, fs = _golden(lambda t: sgn * fe(t), a, b)
        if refine is not None:
            xr, fr = refine(e_r, xs)
            better = (sgn * fr < fs) & (xr > a) & (xr < b)
            xs, fs = np.where(better, xr, xs), np.where(better, sgn * fr, fs)
        split = fs < 0
        dbl = ~split & (fs <= double_tol)
        lo = np.concatenate([lo, a[split], xs[split]])
        hi = np.concatenate([hi, xs[split], b[split]])
        r_i = np.concatenate([r_i, e_r[split], e_r[split]])
        d_rows, d_x = e_r[dbl], xs[dbl]
    if r_i.size and scalar is not None and r_i.size <= SCALAR_MAX:
        roots = _illinois_scalar(scalar(r_i), lo, hi, iters)
    elif r_i.size:
        rr = r_i
        roots = _illinois(lambda sub: fam(rr[sub]), lo, hi, iters,
                          None if scalar is None else (lambda sub: scalar(rr[sub])))
    else:
        roots = np.empty(0)
    rows_out = np.concatenate([r_i, d_rows])
    x_out = np.concatenate([roots, d_x])
    double = np.concatenate([np.zeros(r_i.size, dtype=bool), np.ones(d_rows.size, dtype=bool)])
    return rows_out, x_out, double


@dataclass(frozen=True)
class Roots:
    """Roots of g: pose index, q1 [rad], (cos q2, sin q2), per root (k,)."""

    idx: NDArray[np.int64]
    q1: FloatArray
    q2: FloatArray


def find_roots(
    cf: Coeffs,
    estimates: FloatArray,
    *,
    grid: int = 32,
    domain_grid: int = 24,
    iters: int = 12,
) -> Roots:
    """Every root of g over the whole joint-1 circle, for each pose.

    Args:
        cf: Level-2 coefficients of n poses.
        estimates: Level-1 (or seed) estimates of q1 per pose, (n, m) [rad]; the first one
            anchors the scan (the root nearest it is bracketed first).
        grid: Samples of each loop of g.
        domain_grid: Samples of D(q1) to find the branch points.
    """
    n = cf.k.shape[0]
    anchor = estimates[:, 0] if estimates.shape[1] else np.zeros(n)
    # 1. Branch points: the roots of D (a trigonometric polynomial of degree 2, at most 4 roots).
    d_scale = np.maximum(cf.k**2, 1e-300)
    def dom_fam(r: NDArray[np.int64]):
        cr, sc = cf.take(r), d_scale[r]
        return lambda t: domain(cr, t) / (sc[:, None] if t.ndim == 2 else sc)

    def dom_refine(r: NDArray[np.int64], x: FloatArray) -> tuple[FloatArray, FloatArray]:
        cr = cf.take(r)
        xr = _refine_touch(cr, x)
        return xr, domain(cr, xr) / d_scale[r]

    def dom_scalar(r: NDArray[np.int64]) -> list[ScalarFn]:
        return [_domain_scalar(_row_floats(cf.M, i), float(d_scale[i])) for i in r.tolist()]

    rows, xb, dbl = _periodic_roots(
        dom_fam, n, anchor, domain_grid, 1e-15, iters, dom_refine, dom_scalar
    )
    # A double root of D only touches zero: no interval, but the single q1 there may itself be a
    # solution (the wrist at full stretch makes the elbow circle a point).
    touch_rows, touch_q1 = rows[dbl], xb[dbl]
    keep = ~dbl
    rows, xb = rows[keep], xb[keep]
    order = np.lexsort((xb, rows))
    rows, xb = rows[order], xb[order]
    counts = np.bincount(rows, minlength=n)
    # 2. Loops: whole circle (two loops, sigma = +-1) or the intervals where D >= 0.
    whole = (counts == 0) & (domain(cf, anchor) > 0)
    w_idx = np.nonzero(whole)[0]
    L_idx = [w_idx, w_idx]
    L_lo = [anchor[w_idx], anchor[w_idx]]
    L_hi = [anchor[w_idx] + TWO_PI] * 2
    L_sig = [np.ones(w_idx.size), -np.ones(w_idx.size)]
    L_kind = [np.zeros(w_idx.size, dtype=bool)] * 2
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    for m in (2, 4):
        sel = np.nonzero(counts == m)[0]
        if not sel.size:
            continue
        b = xb[starts[sel, None] + np.arange(m)]  # (s, m) sorted roots
        mid = 0.5 * (b[:, 0] + b[:, 1])
        first_pos = domain(cf.take(sel), mid) > 0
        for j in range(0, m, 2):
            lo = np.where(first_pos, b[:, j], b[:, (j + 1) % m])
            hi = np.where(first_pos, b[:, j + 1], b[:, (j + 2) % m])
            hi = np.where(hi < lo, hi + TWO_PI, hi)
            L_idx.append(sel)
            L_lo.append(lo)
            L_hi.append(hi)
            L_sig.append(np.ones(sel.size))
            L_kind.append(np.ones(sel.size, dtype=bool))
    li = np.concatenate(L_idx).astype(np.int64)
    llo, lhi = np.concatenate(L_lo), np.concatenate(L_hi)
    lsig, lkind = np.concatenate(L_sig), np.concatenate(L_kind)
    if touch_rows.size:
        cr_t = cf.take(touch_rows)
        touch_q1 = _refine_touch(cr_t, touch_q1)
        c2_t, s2_t, g_t = branch(cr_t, touch_q1, np.zeros(touch_q1.shape))
        hit = np.abs(g_t) <= 1e-5  # then polished by Newton on (q1, q2) and checked by FK
        touch = Roots(touch_rows[hit], touch_q1[hit], np.arctan2(s2_t, c2_t)[hit])
    else:
        touch = Roots(touch_rows, touch_q1, touch_q1)
    if li.size == 0:
        return touch

    def loop_fam(r: NDArray[np.int64], full: bool = False):
        cr = cf.take(li[r])
        lo, kind, sig = llo[r], lkind[r], lsig[r]
        hs = (lhi[r] - lo) * 0.5
        cols = (lo[:, None], hs[:, None], kind[:, None], sig[:, None])
        # Whole-circle loops come before interval loops in ``li``, and bracket rows keep that
        # order unless a split bracket was appended: then the rows [:nw] are whole-circle loops
        # (q1 = lo + u, no trigonometry of u) and [nw:] interval loops. Otherwise (nw = -1)
        # both forms are taken for every row, as np.where picks them.
        nw = int(kind.size - np.count_nonzero(kind))
        if kind.size and nw and nw < kind.size and (kind[:nw].any() or not kind[nw:].all()):
            nw = -1

        def interval(
            u: FloatArray, lo_: FloatArray, hs_: FloatArray
        ) -> tuple[FloatArray, FloatArray]:
            """q1 and the branch sign on interval loops for 1-D u."""
            q_int = 1.0 - np.cos(u)
            q_int *= hs_
            q_int += lo_
            # sin u >= 0 from the sign of tan(u / 2) (a tenth of the cost of np.sin): the
            # same sign for every float, -0.0 included; only u/2 may underflow to -0.0.
            t = np.tan(0.5 * u)
            pos = (t > 0) | ((t == 0) & (u >= 0))
            return q_int, np.where(pos, 1.0, -1.0)

        def q1_sigma(u: FloatArray) -> tuple[FloatArray, FloatArray]:
            if u.ndim == 2:
                lo_, hs_, kind_, sig_ = cols
                cu, su = _trig(u)
                q_int = 1.0 - cu
                q_int *= hs_
                q_int += lo_
                q1 = np.where(kind_, q_int, lo_ + u)
                return q1, np.where(kind_, np.where(su >= 0, 1.0, -1.0), sig_)
            if nw == u.size:
                return lo + u, sig
            if nw == 0:
                return interval(u, lo, hs)
            if nw > 0:
                q1, sg = np.empty_like(u), np.empty_like(u)
                np.add(lo[:nw], u[:nw], out=q1[:nw])
                sg[:nw] = sig[:nw]
                q1[nw:], sg[nw:] = interval(u[nw:], lo[nw:], hs[nw:])
                return q1, sg
            q_int, sg = interval(u, lo, hs)
            return np.where(kind, q_int, lo + u), np.where(kind, sg, sig)

        def gfun(u: FloatArray) -> FloatArray:
            return branch(cr, *q1_sigma(u))[2]

        return (gfun, q1_sigma, cr) if full else gfun

    # Anchor each loop's grid at the estimate: u where q1(u) is nearest it.
    est = anchor[li]
    frac = np.clip((est - llo) / np.where(lhi > llo, lhi - llo, 1.0), 0.0, 1.0)
    u_anchor = np.where(lkind, np.arccos(np.clip(1.0 - 2.0 * frac, -1.0, 1.0)), 0.0)
    def loop_scalar(r: NDArray[np.int64]) -> list[ScalarFn]:
        fs = []
        for j in r.tolist():
            m = _row_floats(cf.M, int(li[j]))
            lo = float(llo[j])
            if lkind[j]:
                fs.append(_interval_loop(m, cf.d5, lo, float((lhi[j] - llo[j]) * 0.5)))
            else:
                fs.append(_circle_loop(m, cf.d5, lo, float(lsig[j])))
        return fs

    # Extrema of g within 1e-6 of zero are kept as candidates too: at a doubly singular pose
    # the root sits at a branch point and rounding in D hides the sign change; the Newton polish
    # on (q1, q2) and the FK check decide.
    r, u, _ = _periodic_roots(loop_fam, li.size, u_anchor, grid, 1e-6, iters, None, loop_scalar)
    if r.size <= SCALAR_MAX:
        q1l, c2l, s2l = [], [], []
        for j, uj in zip(r.tolist(), u.tolist(), strict=True):
            lo_j = float(llo[j])
            if lkind[j]:
                q1j = (1.0 - math.cos(uj)) * float((lhi[j] - llo[j]) * 0.5) + lo_j
                sgj = 1.0 if math.sin(uj) >= 0 else -1.0
            else:
                q1j, sgj = lo_j + uj, float(lsig[j])
            c2j, s2j, _ = _branch_float(_row_floats(cf.M, int(li[j])), cf.d5, q1j, sgj)
            q1l.append(q1j)
            c2l.append(c2j)
            s2l.append(s2j)
        q1, c2, s2 = np.array(q1l), np.array(c2l), np.array(s2l)
    else:
        _, q1_sigma, cr = loop_fam(r, full=True)
        q1, sg = q1_sigma(u)
        c2, s2, _ = branch(cr, q1, sg)
    return Roots(
        np.concatenate([li[r], touch.idx]),
        np.concatenate([q1, touch.q1]),
        np.concatenate([np.arctan2(s2, c2), touch.q2]),
    )
