"""Jerk limiting: a smoothed, locally slowed path time law, and Ruckig for state-to-state moves.

This is the only module that imports :mod:`ruckig`. Only state-to-state calls are made:
``intermediate_positions`` is never set (the PyPI edition computes those in a cloud service).

The path time law is built in two steps, both exact piecewise polynomials in time:

1. :class:`BoxSmoothedLaw`: TOPP-RA's constant-acceleration law s(t) averaged over a sliding
   window of width tau. The averaged law's path jerk is (sdd(t) - sdd(t - tau)) / tau, so it is
   bounded, and it keeps every property of the input: it stays on the path, is monotone, and
   starts and ends at rest. For a single joint and tau = a_max / j_max this is exactly the
   time-optimal jerk-limited S-curve of a trapezoidal velocity profile.
2. :class:`TimeWarp`: a smooth local slow-down t -> t'(t) with dt'/dt = k(t) >= 1, a uniform
   cubic B-spline. Where the smoothed law exceeds a limit by a factor r (in the time-scaling
   sense: velocity ~ 1/k, acceleration ~ 1/k^2, jerk ~ 1/k^3), k is raised there; a few passes
   make every limit hold on a dense check grid, and a final uniform factor makes it hold exactly
   on that grid whatever the iteration did.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import ruckig
from scipy.ndimage import maximum_filter1d
from scipy.sparse import csr_matrix

from planner.types import FloatArray, TimingError

logger = logging.getLogger(__name__)

JUMP_SIDE = 1e-9
"""Offset [s per s of duration] at which both sides of a possible jerk jump are checked."""

STALL = 0.999
"""A warp pass that leaves the largest limit ratio above this fraction of the previous one
has stalled (see :func:`jerk_limited_law`)."""

PathEvaluator = Callable[[FloatArray, int], FloatArray]
"""``evaluate(s, order)``: the path's ``order``-th derivative at ``s``, (n,) -> (n, dof)."""

REFINE_MARGIN = 2e-4
"""Headroom kept below every limit on the refined final check, for the variation between its
samples (cells of at most check_period / refine)."""


class BoxSmoothedLaw:
    """TOPP-RA's constant-acceleration time law averaged over a window of width tau.

    Time runs from 0 to ``duration = T + tau`` where T is the input law's duration.
    """

    def __init__(self, gridpoints: FloatArray, x: FloatArray, tau: float) -> None:
        """Builds the law.

        Args:
            gridpoints: Path parameters, shape (N + 1,), strictly increasing, from 0 to L.
            x: Squared path speed at the gridpoints, shape (N + 1,), 0 at both ends.
            tau: Window width [s], > 0.

        Raises:
            TimingError: stage "ruckig" (the jerk stage) if the input law stops inside the path.
        """
        sd = np.sqrt(np.maximum(x, 0.0))
        ds = np.diff(gridpoints)
        speed_sum = sd[:-1] + sd[1:]
        if np.any(speed_sum <= 0.0):
            raise TimingError("ruckig", "the time-optimal law stops inside the path")
        dt = 2.0 * ds / speed_sum
        self.breaks = np.concatenate([[0.0], np.cumsum(dt)])
        self.accel = np.diff(sd**2) / (2.0 * ds)
        self.s0, self.sd0 = gridpoints[:-1], sd[:-1]
        # Integral of s(t) at the breakpoints: the averaged law is a difference of it.
        pieces = self.s0 * dt + 0.5 * self.sd0 * dt**2 + self.accel * dt**3 / 6.0
        self.integral = np.concatenate([[0.0], np.cumsum(pieces)])
        self.length = float(gridpoints[-1])
        self.tau = float(tau)
        self.raw_duration = float(self.breaks[-1])
        self.duration = self.raw_duration + self.tau

    def _raw(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns s, sd, sdd and the integral of s of the input law at times t (any real)."""
        i = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.accel.size - 1)
        dt = t - self.breaks[i]
        u, v0, s0 = self.accel[i], self.sd0[i], self.s0[i]
        s = s0 + dt * (v0 + 0.5 * u * dt)
        sd = v0 + u * dt
        sdd = u
        integral = self.integral[i] + dt * (s0 + dt * (0.5 * v0 + u * dt / 6.0))
        before, after = t <= 0.0, t >= self.raw_duration
        if before.any():
            s, sd, sdd, integral = (np.where(before, 0.0, x) for x in (s, sd, sdd, integral))
        if after.any():
            s = np.where(after, self.length, s)
            sd, sdd = np.where(after, 0.0, sd), np.where(after, 0.0, sdd)
            integral = np.where(
                after, self.integral[-1] + self.length * (t - self.raw_duration), integral
            )
        return s, sd, sdd, integral

    def __call__(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns s, ds/dt, d2s/dt2, d3s/dt3 at times t in [0, duration], each shape (n,)."""
        t = np.asarray(t, dtype=float)
        end, start = self._raw(t), self._raw(t - self.tau)
        s = np.clip((end[3] - start[3]) / self.tau, 0.0, self.length)
        return (
            s,
            np.maximum((end[0] - start[0]) / self.tau, 0.0),
            (end[1] - start[1]) / self.tau,
            (end[2] - start[2]) / self.tau,
        )

    def kinks(self) -> FloatArray:
        """Returns the times where the path jerk jumps, shape (k,) [s]."""
        kinks = np.concatenate([self.breaks, self.breaks + self.tau])
        return kinks[(kinks >= 0.0) & (kinks <= self.duration)]

    def time_at(self, s_target: FloatArray) -> FloatArray:
        """Returns the first time at which the law reaches each path parameter, shape (m,).

        Args:
            s_target: Path parameters in [0, L], shape (m,), non-decreasing.
        """
        s_target = np.asarray(s_target, dtype=float)
        # The average over [t - tau, t] of the raw law lies between s(t - tau) and s(t), so
        # the answer lies in [t_raw, t_raw + tau], t_raw the raw law's time at s_target.
        i = np.clip(np.searchsorted(self.s0, s_target, side="right") - 1, 0, self.accel.size - 1)
        ds = s_target - self.s0[i]
        u, v0 = self.accel[i], self.sd0[i]
        v1 = np.sqrt(np.maximum(v0**2 + 2.0 * u * ds, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = np.where(v0 + v1 > 0.0, 2.0 * ds / (v0 + v1), 0.0)
        lo = np.clip(self.breaks[i] + dt - 1e-9, 0.0, self.duration)
        hi = np.clip(lo + self.tau + 2e-9, 0.0, self.duration)
        # Safeguarded Newton on the monotone law: each step keeps [lo, hi] around the root
        # (s(lo) < target <= s(hi)) and bisects whenever Newton would leave it; it stops once
        # every step is below tol (or the bracket is that narrow): s(t) is a difference of
        # integrals divided by tau, so its rounding noise grows with the duration, and steps
        # of ~1e-13 s can repeat forever on a long law. It starts from the end
        # of the bracket from which Newton does not overshoot: the upper end where the law is
        # convex (accelerating), the lower one where it is concave.
        t = 0.5 * (lo + hi)
        t = np.where(self(t)[2] > 0.0, hi, lo)
        ends = (s_target <= 0.0) | (s_target >= self.length)  # set below, exactly
        tol = 1e-12 * max(1.0, self.duration)
        for _ in range(60):
            s, sd, _, _ = self(t)
            below = s < s_target
            lo, hi = np.where(below, t, lo), np.where(below, hi, t)
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = t - (s - s_target) / sd
            inside = np.isfinite(newton) & (newton >= lo) & (newton <= hi)
            t_next = np.where(inside, newton, 0.5 * (lo + hi))
            done = ends | (np.abs(t_next - t) <= tol) | (hi - lo <= tol)
            t = t_next
            if np.all(done):
                break
        t[s_target <= 0.0] = 0.0
        t[s_target >= self.length] = self.duration
        return t


class TimeWarp:
    """A smooth time stretch: new time t'(t) = integral of k from 0 to t, k a cubic B-spline.

    k is a uniform cubic B-spline on [0, duration] (cells of width h, coefficient m centred on
    cell m - 1); it and its integral are evaluated here in closed form, per cell, rather than
    through scipy's BSpline (whose construction dominated the passes).
    """

    # Integrals from the cell start of the four uniform cubic basis functions, in u in [0, 1]:
    # the antiderivatives of (1-u)^3/6, (3u^3-6u^2+4)/6, (-3u^3+3u^2+3u+1)/6 and u^3/6.
    _B_AT_1 = np.array([1.0, 11.0, 11.0, 1.0]) / 24.0

    def __init__(self, duration: float, spacing: float) -> None:
        """Starts as the identity (k = 1) on [0, duration] with knots every ~spacing seconds."""
        self.duration = float(duration)
        n = max(4, int(np.ceil(self.duration / spacing)))
        self.h = self.duration / n
        self.coef = np.ones(n + 3)
        self._cum: FloatArray | None = None

    def _cell_starts(self) -> FloatArray:
        """New time at the start of each cell, shape (cells + 1,) (the last is the duration)."""
        if self._cum is None:
            c = self.coef
            per_cell = self.h * (self._B_AT_1[0] * (c[:-3] + c[3:])
                                 + self._B_AT_1[1] * (c[1:-2] + c[2:-1]))
            self._cum = np.concatenate([[0.0], np.cumsum(per_cell)])
        return self._cum

    @property
    def new_duration(self) -> float:
        """The warped duration [s]."""
        return float(self._cell_starts()[-1])

    def _cell(self, t: FloatArray) -> tuple[np.ndarray, FloatArray]:
        x = np.clip(np.asarray(t, dtype=float), 0.0, self.duration) / self.h
        i = np.clip(x.astype(int), 0, self.coef.size - 4)
        return i, x - i

    def rates(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Returns k, dk/dt, d2k/dt2 at old times t in [0, duration]."""
        i, u = self._cell(t)
        c0, c1, c2, c3 = (self.coef[i + m] for m in range(4))
        w = 1.0 - u
        u2 = u * u
        k = (c0 * w**3 + c1 * (3.0 * u2 * u - 6.0 * u2 + 4.0)
             + c2 * (-3.0 * u2 * u + 3.0 * u2 + 3.0 * u + 1.0) + c3 * u2 * u) / 6.0
        dk = (-0.5 * c0 * w * w + c1 * (1.5 * u2 - 2.0 * u) + c2 * (-1.5 * u2 + u + 0.5)
              + 0.5 * c3 * u2) / self.h
        ddk = (c0 * w + c1 * (3.0 * u - 2.0) + c2 * (1.0 - 3.0 * u) + c3 * u) / self.h**2
        return k, dk, ddk

    def basis(self, t: FloatArray) -> tuple[np.ndarray, FloatArray, FloatArray, FloatArray]:
        """Returns the first coefficient index (n,) and the 4 basis values and their first and
        second derivatives at old times t, each shape (n, 4): k(t) = sum(values * coef[i:i+4])."""
        i, u = self._cell(t)
        u = u[:, None]
        w = 1.0 - u
        values = np.hstack([w**3, 3 * u**3 - 6 * u**2 + 4, -3 * u**3 + 3 * u**2 + 3 * u + 1,
                            u**3]) / 6.0
        first = np.hstack([-(w**2) / 2, 3 * u**2 / 2 - 2 * u, -3 * u**2 / 2 + u + 0.5, u**2 / 2])
        second = np.hstack([w, 3 * u - 2, -3 * u + 1, u])
        return i, values, first / self.h, second / self.h**2

    def rates_from_basis(
        self, basis: tuple[np.ndarray, FloatArray, FloatArray, FloatArray]
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Returns k, dk/dt, d2k/dt2 from :meth:`basis` (fast for a fixed set of times)."""
        i, values, first, second = basis
        c = self.coef[i[:, None] + np.arange(4)]
        return (values * c).sum(axis=1), (first * c).sum(axis=1), (second * c).sum(axis=1)

    def _integral_in_cell(self, i: np.ndarray, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Returns the new time and k at cell i, fraction u (arrays of one shape)."""
        c0, c1, c2, c3 = (self.coef[i + m] for m in range(4))
        w = 1.0 - u
        u2 = u * u
        u3 = u2 * u
        u4 = u3 * u
        integral = (c0 * (1.0 - w**4) / 24.0 + c1 * (0.75 * u4 - 2.0 * u3 + 4.0 * u) / 6.0
                    + c2 * (-0.75 * u4 + u3 + 1.5 * u2 + u) / 6.0 + c3 * u4 / 24.0)
        k = (c0 * w**3 + c1 * (3 * u3 - 6 * u2 + 4) + c2 * (-3 * u3 + 3 * u2 + 3 * u + 1)
             + c3 * u3) / 6.0
        return self._cell_starts()[i] + self.h * integral, k

    def new_time(self, t: FloatArray) -> FloatArray:
        """Maps old times to new times."""
        i, u = self._cell(t)
        return self._integral_in_cell(i, u)[0]

    def old_time(self, t_new: FloatArray) -> FloatArray:
        """Maps new times to old times (Newton in the cell of the monotone map)."""
        t_new = np.clip(np.asarray(t_new, dtype=float), 0.0, self.new_duration)
        cum = self._cell_starts()
        i = np.clip(np.searchsorted(cum, t_new, side="right") - 1, 0, self.coef.size - 4)
        width = cum[i + 1] - cum[i]
        u = np.clip((t_new - cum[i]) / width, 0.0, 1.0)
        for _ in range(6):
            value, k = self._integral_in_cell(i, u)
            u = np.clip(u - (value - t_new) / (self.h * k), 0.0, 1.0)
        return np.minimum((i + u) * self.h, self.duration)

    def raise_to(self, t: FloatArray, need: FloatArray, radius: int) -> None:
        """Raises k so that k >= need at the given old times (up to spline smoothing).

        Each coefficient becomes the largest need within ``radius`` knot cells; a cubic
        B-spline is a convex combination of 4 neighbouring coefficients, so with radius >= 2
        the spline is at least the need at every sample.
        """
        cells = np.clip((t / self.h).astype(int), 0, self.coef.size - 4)
        per_cell = np.ones(self.coef.size - 3)
        np.maximum.at(per_cell, cells, need)
        # Coefficient c_m is centred on cell m - 1 (support cells m-3..m).
        padded = np.concatenate([[1.0], per_cell, [1.0, 1.0]])
        grown = maximum_filter1d(padded, size=2 * radius + 1, mode="nearest")
        self.coef = np.maximum(self.coef, grown)
        self._cum = None

    def set_coefficients(self, coef: FloatArray) -> None:
        """Replaces the spline coefficients, shape (cells + 3,), all >= 1."""
        self.coef = np.asarray(coef, dtype=float).copy()
        self._cum = None

    def scale(self, factor: float) -> None:
        """Multiplies k by a constant: every limit ratio then falls exactly as a time scaling."""
        self.coef = self.coef * factor
        self._cum = None


def warped_path_derivatives(
    law: BoxSmoothedLaw, warp: TimeWarp, t_old: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Returns s and its first three derivatives with respect to new time, at old times t_old."""
    s, s1, s2, s3 = law(t_old)
    k, dk, ddk = warp.rates(t_old)
    v = s1 / k
    a = s2 / k**2 - s1 * dk / k**3
    j = s3 / k**3 - 3.0 * s2 * dk / k**4 - s1 * ddk / k**4 + 3.0 * s1 * dk**2 / k**5
    return s, v, a, j


def _path_derivatives(
    evaluate: PathEvaluator, s: FloatArray, orders: tuple[int, ...]
) -> list[FloatArray]:
    """Returns the path's derivatives of the given orders at s, each joint-major (dof, n).

    Uses the path's ``derivatives_by_joint(s, orders)`` when it has one (planner.timing's path
    does: one piece lookup for every order, arithmetic along contiguous rows).
    """
    by_joint = getattr(evaluate, "derivatives_by_joint", None)
    if by_joint is not None:
        return list(by_joint(s, orders))
    return [np.ascontiguousarray(evaluate(s, order).T) for order in orders]


def _path_joint_derivatives(
    evaluate: PathEvaluator, s: FloatArray, points: np.ndarray, joints: np.ndarray
) -> list[FloatArray]:
    """Returns orders 1-3 of the path at s[points] for one joint each, each shape (m,).

    Uses the path's ``joint_derivatives(s, joints)`` when it has one (only the coefficients of
    the requested joints are read); otherwise evaluates every joint and picks.
    """
    single = getattr(evaluate, "joint_derivatives", None)
    if single is not None:
        return list(single(s[points], joints))
    return [x[joints, points] for x in _path_derivatives(evaluate, s, (1, 2, 3))]


def joint_derivatives(
    evaluate: PathEvaluator, s: FloatArray, sd: FloatArray, sdd: FloatArray, sddd: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Returns q, qd, qdd, qddd, each shape (n, dof), of q(t) = p(s(t)) by the chain rule."""
    p0, p1, p2, p3 = _path_derivatives(evaluate, s, (0, 1, 2, 3))
    qd = p1 * sd
    qdd = p1 * sdd + p2 * sd**2
    qddd = p1 * sddd + 3.0 * p2 * (sd * sdd) + p3 * sd**3
    return p0.T, qd.T, qdd.T, qddd.T


@dataclass(frozen=True)
class LawResult:
    """A jerk-limited time law: the smoothed law, its warp and what the check found.

    Attributes:
        law: The smoothed TOPP-RA law (old time).
        warp: The time warp (old time -> new time).
        utilisation: Peak |value| / limit per joint on the check grid, keys "velocity",
            "acceleration", "jerk", each shape (dof,).
        iterations: Number of warp passes.
    """

    law: BoxSmoothedLaw
    warp: TimeWarp
    utilisation: dict[str, FloatArray]
    iterations: int


def jerk_limited_law(
    evaluate: PathEvaluator,
    gridpoints: FloatArray,
    x: FloatArray,
    v_max: FloatArray,
    a_max: FloatArray,
    j_max: FloatArray,
    *,
    extra_check_times: Callable[[BoxSmoothedLaw], FloatArray] | None = None,
    target: float = 0.998,
    check_period: float = 1e-3,
    knot_spacing: float = 0.1,
    max_iterations: int = 6,
    deadline_check: Callable[[], None] | None = None,
    refine: int = 16,
    refine_above: float = 0.9,
) -> LawResult:
    """Returns a time law along the path that respects every velocity, acceleration, jerk limit.

    Args:
        evaluate: The path, see :data:`PathEvaluator`.
        gridpoints: TOPP-RA gridpoints, shape (N + 1,).
        x: TOPP-RA squared path speed at the gridpoints, shape (N + 1,).
        v_max, a_max, j_max: Joint limits, shape (dof,) [rad/s, rad/s^2, rad/s^3].
        extra_check_times: Old times to check besides the uniform grid and the law's kinks
            (for example the waypoints, where the path's third derivative may jump).
        target: Fraction of each limit the law aims at on the check grid; the rest covers the
            variation between check samples.
        check_period: Spacing of the uniform check grid in old time [s].
        knot_spacing: Knot spacing of the warp [s].
        max_iterations: Warp passes before the uniform fallback factor.
        deadline_check: Called between passes and once more at the end; raises when the
            deadline has passed (the error goes through to the caller).
        refine: Samples per check cell in the final check of cells near a limit.
        refine_above: A cell is refined when a limit ratio at either end exceeds this.

    Returns:
        The law, its warp and its utilisation.
    """
    v_lim, a_lim, j_lim = (np.asarray(m, dtype=float) * target for m in (v_max, a_max, j_max))
    tau = float(np.max(np.asarray(a_max) / np.asarray(j_max)))
    law = BoxSmoothedLaw(gridpoints, x, tau)
    warp = TimeWarp(law.duration, knot_spacing)
    n = max(2, int(np.ceil(law.duration / check_period)) + 1)
    jumps = [law.kinks()]
    if extra_check_times is not None:
        jumps.append(extra_check_times(law))
    # The jerk may jump at these times, and which piece a sample exactly there sees depends on
    # rounding (a kink at t0 + tau, a waypoint time found by Newton): each is sampled
    # JUMP_SIDE before and after instead, so that both one-sided values are checked.
    side = JUMP_SIDE * max(1.0, law.duration)
    parts = [np.linspace(0.0, law.duration, n), *(j - side for j in jumps),
             *(j + side for j in jumps)]
    t = np.unique(np.clip(np.concatenate(parts), 0.0, law.duration))
    s, s1, s2, s3 = law(t)
    p1, p2, p3 = _path_derivatives(evaluate, s, (1, 2, 3))  # (dof, n) each
    # With k = dt'/dt, the joint derivatives in new time are combinations of three fixed
    # arrays (derivatives in old time): qd = V0 / k, qdd = A0 / k^2 - A1 dk / k^3,
    # qddd = J0 / k^3 - (3 A0 dk + A1 ddk) / k^4 + 3 A1 dk^2 / k^5. They are computed once,
    # already divided by the limits; a pass only recomputes the per-sample factors in k.
    # Arrays are (dof, n): reductions over the joints then run along contiguous rows.
    a1 = p1 * s1
    a0 = p1 * s2 + p2 * s1**2
    j0 = p1 * s3 + 3.0 * p2 * (s1 * s2) + p3 * s1**3
    v_col, a_col, j_col = v_lim[:, None], a_lim[:, None], j_lim[:, None]
    v0 = np.abs(a1) / v_col
    a0_a, a1_a = a0 / a_col, a1 / a_col
    j0_j, a0_j, a1_j = j0 / j_col, a0 / j_col, a1 / j_col
    del p1, p2, p3, a0, a1, j0

    # k, dk/dt and d2k/dt2 at every sample are sparse linear maps of the warp's coefficients
    # (4 basis functions per sample): one matrix-vector product each per pass.
    # Rows 0..n-1 give k, n..2n-1 dk/dt, 2n..3n-1 d2k/dt2.
    index, values, d1, d2 = warp.basis(t)
    columns = np.tile((index[:, None] + np.arange(4)).ravel(), 3)
    indptr = np.arange(0, 12 * t.size + 1, 4)
    basis = csr_matrix((np.concatenate([values.ravel(), d1.ravel(), d2.ravel()]), columns,
                        indptr), shape=(3 * t.size, warp.coef.size))
    v0_max = v0.max(axis=0)

    def ratios() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns k (n,) and the limit ratios (value / target limit): the largest velocity
        ratio per sample (n,), and the acceleration and jerk ratios per joint (dof, n)."""
        k, dk, ddk = (basis @ warp.coef).reshape(3, t.size)
        inv = 1.0 / k
        inv2 = inv * inv
        inv3 = inv2 * inv
        inv4 = inv3 * inv
        a_r = np.abs(a0_a * inv2 - a1_a * (dk * inv3))
        j_r = np.abs(j0_j * inv3 - a0_j * (3.0 * dk * inv4)
                     - a1_j * ((ddk - 3.0 * dk * dk * inv) * inv4))
        return k, v0_max * inv, a_r, j_r

    def combined() -> tuple[FloatArray, FloatArray]:
        """Returns the time-scaling factor that would bring each sample to its limits, and k."""
        k, v_r, a_r, j_r = ratios()
        return np.maximum(v_r, np.maximum(np.sqrt(a_r.max(axis=0)),
                                          np.cbrt(j_r.max(axis=0)))), k

    # A pass recomputes every sample: sparse products and whole-array arithmetic cost less
    # than gathering the samples whose coefficients changed.
    r, k_now = combined()

    def finished_duration() -> float:
        """The duration once the uniform factor below has been applied."""
        return warp.new_duration * max(1.0, float(r.max()))

    # The warp with the shortest finished duration seen so far: a pass may lengthen it.
    best = (finished_duration(), warp.coef.copy(), r)
    iterations = 0
    previous = np.inf
    radius = 1
    for iterations in range(1, max_iterations + 1):  # noqa: B007 (reported)
        worst_now = float(r.max())
        # Close enough: a uniform factor below settles the last fraction of a percent.
        if worst_now <= 1.003:
            break
        if worst_now > previous * STALL:
            # A pass that barely helped: the few samples left sit where a radius-1 raise is
            # averaged away by lower neighbouring coefficients (the spline is a convex
            # combination of 4 of them). One radius-2 pass covers them; whether it or the
            # uniform factor costs less time is kept by ``best``.
            if radius == 2:
                break
            radius = 2
        previous = worst_now
        if deadline_check is not None:
            deadline_check()
        bad = r > 1.0
        warp.raise_to(t[bad], k_now[bad] * r[bad] * 1.002, radius=radius)
        r, k_now = combined()
        if finished_duration() < best[0]:
            best = (finished_duration(), warp.coef.copy(), r)
    if not np.array_equal(warp.coef, best[1]):
        warp.set_coefficients(best[1])
        r = best[2]
    r_max = float(r.max())
    if r_max > 1.0:
        logger.debug("jerk-limited law: uniform factor %.4f", r_max)
        warp.scale(r_max)
    _, _, ra, rj = ratios()
    rv = v0 / (basis @ warp.coef)[: t.size]

    def rescale(factor: float) -> None:
        """Applies a uniform factor to the warp; the ratios fall exactly as a time scaling."""
        nonlocal rv, ra, rj
        warp.scale(factor)
        rv, ra, rj = rv / factor, ra / factor**2, rj / factor**3

    # Between check samples: every cell that comes near a limit is sampled again at
    # ``refine`` points inside; a uniform time scaling (k times a constant divides velocity,
    # acceleration and jerk by c, c^2, c^3 exactly) then makes the largest ratio found there
    # at most 1 - REFINE_MARGIN of the true limits.
    # Per joint and cell: a joint is sampled again inside a cell when one of its ratios at
    # either end exceeds refine_above (a joint below that at both ends is trusted as in an
    # unrefined cell); the law and the warp are evaluated once per inner point.
    joint_near = np.maximum(rv, np.maximum(ra, rj)) * target  # (dof, n)
    pair_near = np.maximum(joint_near[:, :-1], joint_near[:, 1:]) > refine_above
    cells = np.flatnonzero(pair_near.any(axis=0))
    if cells.size:
        frac = np.arange(1, refine) / refine
        inside = (t[cells, None] + np.diff(t)[cells, None] * frac).ravel()
        s_in, sd, sdd, sddd = warped_path_derivatives(law, warp, inside)
        joints, points = np.nonzero(np.repeat(pair_near[:, cells], refine - 1, axis=1))
        q1, q2, q3 = _path_joint_derivatives(evaluate, s_in, points, joints)
        sd, sdd, sddd = sd[points], sdd[points], sddd[points]
        qd = q1 * sd
        qdd = q1 * sdd + q2 * sd**2
        qddd = q1 * sddd + 3.0 * q2 * (sd * sdd) + q3 * sd**3
        v_true, a_true, j_true = (np.asarray(m, dtype=float)[joints]
                                  for m in (v_max, a_max, j_max))
        worst = max(np.max(np.abs(qd) / v_true), np.sqrt(np.max(np.abs(qdd) / a_true)),
                    np.cbrt(np.max(np.abs(qddd) / j_true)),
                    float(np.max(joint_near)) ** (1.0 / 3.0))
        if worst > 1.0 - REFINE_MARGIN:
            logger.debug("jerk-limited law: refined check, uniform factor %.6f", worst)
            rescale(worst / (1.0 - REFINE_MARGIN))
    if deadline_check is not None:
        deadline_check()
    utilisation = {
        "velocity": rv.max(axis=1) * target,
        "acceleration": ra.max(axis=1) * target,
        "jerk": rj.max(axis=1) * target,
    }
    return LawResult(law=law, warp=warp, utilisation=utilisation, iterations=iterations)


@dataclass(frozen=True)
class JointMove:
    """A rest-to-rest jerk-limited joint move: per joint, piecewise constant jerk.

    Attributes:
        starts: Phase start times, shape (dof, P) [s].
        positions, velocities, accelerations, jerks: State at each phase start and the phase's
            jerk, each shape (dof, P) [rad, rad/s, rad/s^2, rad/s^3].
        target: Final position, shape (dof,) [rad].
        duration: Duration [s].
    """

    starts: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    jerks: FloatArray
    target: FloatArray
    duration: float

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns q, qd, qdd, qddd at times t, each shape (n, dof); at rest outside the move."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        dof = self.starts.shape[0]
        q = np.empty((t.size, dof))
        qd, qdd, qddd = np.empty_like(q), np.empty_like(q), np.empty_like(q)
        for d in range(dof):
            i = np.clip(np.searchsorted(self.starts[d], t, side="right") - 1, 0, None)
            dt = t - self.starts[d, i]
            p0, v0, a0 = self.positions[d, i], self.velocities[d, i], self.accelerations[d, i]
            jj = self.jerks[d, i]
            q[:, d] = p0 + v0 * dt + 0.5 * a0 * dt**2 + jj * dt**3 / 6.0
            qd[:, d] = v0 + a0 * dt + 0.5 * jj * dt**2
            qdd[:, d] = a0 + jj * dt
            qddd[:, d] = jj
        end = t >= self.duration
        q[end], qd[end], qdd[end], qddd[end] = self.target, 0.0, 0.0, 0.0
        return q, qd, qdd, qddd


def rest_to_rest(
    current_position: FloatArray,
    target_position: FloatArray,
    max_velocity: FloatArray,
    max_acceleration: FloatArray,
    max_jerk: FloatArray,
) -> JointMove:
    """Returns Ruckig's time-optimal phase-synchronised rest-to-rest move.

    ``Synchronization.Phase`` keeps the move on the straight joint-space line.

    Args:
        current_position, target_position: Joint positions, shape (dof,) [rad].
        max_velocity, max_acceleration, max_jerk: Joint limits, shape (dof,).

    Raises:
        TimingError: stage "ruckig" on a Ruckig error or a negative result.
    """
    dof = len(current_position)
    otg = ruckig.Ruckig(dof)
    inp = ruckig.InputParameter(dof)
    trajectory = ruckig.Trajectory(dof)
    inp.current_position = [float(v) for v in current_position]
    inp.current_velocity = [0.0] * dof
    inp.current_acceleration = [0.0] * dof
    inp.target_position = [float(v) for v in target_position]
    inp.target_velocity = [0.0] * dof
    inp.target_acceleration = [0.0] * dof
    inp.max_velocity = [float(v) for v in max_velocity]
    inp.max_acceleration = [float(v) for v in max_acceleration]
    inp.max_jerk = [float(v) for v in max_jerk]
    inp.synchronization = ruckig.Synchronization.Phase
    try:
        result = otg.calculate(inp, trajectory)
    except (ruckig.RuckigError, RuntimeError) as err:
        raise TimingError("ruckig", f"Ruckig rejected the move: {err}") from err
    if result.value < 0:
        raise TimingError("ruckig", f"Ruckig returned {result.name}")
    profiles = trajectory.profiles[0]
    starts, pos, vel, acc, jer = [], [], [], [], []
    for profile in profiles:
        # Rest to rest: no brake pre-phase; seven phases of constant jerk, then rest.
        durations = np.asarray(profile.t, dtype=float)
        starts.append(np.concatenate([[0.0], np.cumsum(durations)]))
        pos.append(np.asarray(profile.p, dtype=float))
        vel.append(np.asarray(profile.v, dtype=float))
        acc.append(np.asarray(profile.a, dtype=float))
        jer.append(np.concatenate([np.asarray(profile.j, dtype=float), [0.0]]))
    return JointMove(
        starts=np.array(starts), positions=np.array(pos), velocities=np.array(vel),
        accelerations=np.array(acc), jerks=np.array(jer),
        target=np.asarray(target_position, dtype=float).copy(),
        duration=float(trajectory.duration),
    )
