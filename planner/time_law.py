"""The jerk-limited time law along a joint path: TOPP-RA's law box-smoothed, then time-warped.

The law is built in two steps, both exact piecewise polynomials in time:

1. :class:`planner.smoothed_law.BoxSmoothedLaw`: TOPP-RA's constant-acceleration law s(t)
   averaged over a sliding window of width tau = max(a_max / j_max): a bounded path jerk.
2. :class:`planner.time_warp.TimeWarp`: a smooth local slow-down. Where the smoothed law exceeds
   a limit, the warp's rate is raised there; a few passes make every limit hold on a dense check
   grid (1 kHz, every kink of the law and every knot of the path, both sides of each), a uniform
   factor makes it hold exactly on that grid whatever the iteration did, and a last uniform
   factor covers what a refined check finds between the grid samples of cells near a limit.

:func:`jerk_limited` is the default time-law stage of :func:`planner.timing.time_parameterize`.

Tool limits (:class:`planner.tool_limits.ToolAlongPath`) join the check grid as more limit
ratios: the tool point's and the tool's angular speed (|P1| ds/dt / limit, which falls as 1/k
like a joint velocity) and the norms of the tool's accelerations (P1 d2s/dt2 + P2 (ds/dt)^2,
which transform under the warp as a joint acceleration does, component by component). The
refined check between grid samples covers the joints only; the tool keeps the target's margin.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from planner.joint_path import PathEvaluator, QuinticPath, path_derivatives, path_joint_derivatives
from planner.smoothed_law import BoxSmoothedLaw, jerk_bounded_speeds
from planner.time_warp import TimeWarp, warped_path_derivatives
from planner.tool_limits import ToolAlongPath
from planner.types import FloatArray, Limits

logger = logging.getLogger(__name__)

JUMP_SIDE = 1e-9
"""Offset [s per s of duration] at which both sides of a possible jerk jump are checked."""

STALL = 0.999
"""A warp pass that leaves the largest limit ratio above this fraction of the previous one
has stalled (see :func:`jerk_limited_law`)."""

REFINE_MARGIN = 2e-4
"""Headroom kept below every limit on the refined final check, for the variation between its
samples (cells of at most check_period / refine)."""


@dataclass(frozen=True)
class WarpedLaw:
    """A path time law s(t) in final time: the smoothed law seen through its time warp.

    Attributes:
        law: The smoothed TOPP-RA law (old time).
        warp: The time warp (old time -> new time).
        knot_times: When the law reaches each knot of the path, shape (k,) [s]; exactly 0 and
            the duration at the ends.
    """

    law: BoxSmoothedLaw
    warp: TimeWarp
    knot_times: FloatArray

    @property
    def duration(self) -> float:
        """The duration [s]."""
        return self.warp.new_duration

    def __call__(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns s and its first three time derivatives at times t [s], each shape (n,)."""
        return warped_path_derivatives(self.law, self.warp, self.warp.old_time(t))

    def time_at(self, s: FloatArray) -> FloatArray:
        """Returns when the law first reaches each path parameter (non-decreasing), (m,) [s]."""
        return self.warp.new_time(self.law.time_at(s))


def jerk_limited(
    path: QuinticPath,
    gridpoints: FloatArray,
    x: FloatArray,
    limits: Limits,
    deadline_check: Callable[[], None],
    *,
    tool: ToolAlongPath | None = None,
) -> WarpedLaw:
    """The time-law stage: the jerk-limited law along ``path`` from TOPP-RA's speeds.

    Args:
        path: The joint path p(s).
        gridpoints: TOPP-RA gridpoints, shape (N + 1,).
        x: TOPP-RA squared path speed at the gridpoints, shape (N + 1,).
        limits: Joint limits; velocity, acceleration and jerk hold at every instant.
        deadline_check: Raises when the deadline has passed (called between passes).
        tool: Tool limits along the path, held on the check grid too (whose extra times then
            include where the tool speed limit changes), or None.

    Returns:
        The law; the path's knots (where its third derivative may jump) are checked points.

    Raises:
        TimingError: stage "jerk" if TOPP-RA's law stops inside the path.
    """
    old_knot_times: list[tuple[BoxSmoothedLaw, FloatArray]] = []

    def knot_check_times(law: BoxSmoothedLaw) -> FloatArray:
        old_knot_times.append((law, law.time_at(path.s)))
        if tool is None:
            return old_knot_times[-1][1]
        return np.concatenate([old_knot_times[-1][1], law.time_at(tool.boundaries())])

    result = jerk_limited_law(
        path, gridpoints, x, limits.v_max, limits.a_max, limits.j_max,
        extra_check_times=knot_check_times, deadline_check=deadline_check, tool=tool,
    )  # fmt: skip
    warp = result.warp
    knot_times = warp.new_time(next(t for law, t in old_knot_times if law is result.law))
    knot_times[0], knot_times[-1] = 0.0, warp.new_duration
    return WarpedLaw(law=result.law, warp=warp, knot_times=knot_times)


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
    tool: ToolAlongPath | None = None,
) -> LawResult:
    """Returns a time law along the path that respects every velocity, acceleration, jerk limit.

    Args:
        evaluate: The path, see :data:`planner.joint_path.PathEvaluator`.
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
        tool: Tool limits along the path (``evaluate`` must be its path), held on the check
            grid at ``target`` as well, or None.

    Returns:
        The law, its warp and its utilisation.
    """
    tau = float(np.max(np.asarray(a_max) / np.asarray(j_max)))
    # Two seeds when they differ: TOPP-RA's law, and the same with the speed capped where the
    # path's third derivative alone breaks a jerk limit (a short sharp dip, such as a small
    # blend, that the warp can only cover by slowing a stretch of several knots or the whole
    # path, see :func:`planner.smoothed_law.jerk_bounded_speeds`). The shorter result is kept
    # (TOPP-RA's on a tie): the cap costs time where the warp alone did better.
    p1, p2, p3 = (d.T for d in path_derivatives(evaluate, gridpoints, (1, 2, 3)))
    capped = jerk_bounded_speeds(p1, p2, p3, np.diff(gridpoints), x, a_max, j_max)
    def seeded(seed: FloatArray) -> LawResult:
        return _seeded_law(evaluate, gridpoints, seed, tau, v_max, a_max, j_max,
                           extra_check_times, target, check_period, knot_spacing,
                           max_iterations, deadline_check, refine, refine_above, tool)  # fmt: skip

    first = seeded(x)
    # The warp only slows a law down, so the capped seed's smoothed duration bounds its result
    # from below: when that is no shorter than TOPP-RA's result, the capped seed cannot win.
    if capped is x or BoxSmoothedLaw(gridpoints, capped, tau).duration >= first.warp.new_duration:
        return first
    return min((first, seeded(capped)), key=lambda res: res.warp.new_duration)


def _seeded_law(
    evaluate: PathEvaluator, gridpoints: FloatArray, x: FloatArray, tau: float,
    v_max: FloatArray, a_max: FloatArray, j_max: FloatArray,
    extra_check_times: Callable[[BoxSmoothedLaw], FloatArray] | None, target: float,
    check_period: float, knot_spacing: float, max_iterations: int,
    deadline_check: Callable[[], None] | None, refine: int, refine_above: float,
    tool: ToolAlongPath | None,
) -> LawResult:  # fmt: skip
    """:func:`jerk_limited_law` from one seed x (squared path speeds at the gridpoints)."""
    law = BoxSmoothedLaw(gridpoints, x, tau)
    warp = TimeWarp(law.duration, knot_spacing)
    grid = _CheckGrid.build(law, warp, evaluate, (v_max, a_max, j_max), target,
                            extra_check_times, check_period, tool)  # fmt: skip
    r, iterations = _warp_passes(grid, warp, max_iterations, deadline_check)
    r_max = float(r.max())
    if r_max > 1.0:
        logger.debug("jerk-limited law: uniform factor %.4f", r_max)
        warp.scale(r_max)
    _, _, ra, rj = grid.ratios(warp.coef)
    ra = ra[: grid.v0.shape[0]]  # the joints' rows (the tool's follow)
    rv = grid.v0 / (grid.basis @ warp.coef)[: grid.t.size]
    factor = _refined_factor(grid, law, warp, evaluate, (rv, ra, rj), (v_max, a_max, j_max),
                             target, refine, refine_above)  # fmt: skip
    if factor is not None:
        # A uniform factor on the warp: the ratios fall exactly as a time scaling.
        warp.scale(factor)
        rv, ra, rj = rv / factor, ra / factor**2, rj / factor**3
    if deadline_check is not None:
        deadline_check()
    utilisation = {
        "velocity": rv.max(axis=1) * target,
        "acceleration": ra.max(axis=1) * target,
        "jerk": rj.max(axis=1) * target,
    }
    return LawResult(law=law, warp=warp, utilisation=utilisation, iterations=iterations)


@dataclass(frozen=True)
class _CheckGrid:
    """The check samples (old time) and the fixed arrays their limit ratios are made of.

    With k = dt'/dt, the joint derivatives in new time are combinations of three fixed arrays
    (derivatives in old time): qd = V0 / k, qdd = A0 / k^2 - A1 dk / k^3,
    qddd = J0 / k^3 - (3 A0 dk + A1 ddk) / k^4 + 3 A1 dk^2 / k^5. They are computed once,
    already divided by the target limits; a pass only recomputes the per-sample factors in k.
    Arrays are (dof, n): reductions over the joints then run along contiguous rows.

    Attributes:
        t: Check times, shape (n,) [s, old time].
        v0: |V0| / v_lim, shape (dof, n); v0_max its largest per sample, (n,).
        a0_a, a1_a: A0 / a_lim, A1 / a_lim, each (dof, n).
        j0_j, a0_j, a1_j: J0 / j_lim, A0 / j_lim, A1 / j_lim, each (dof, n).
        basis: k, dk/dt and d2k/dt2 at every sample as a sparse linear map of the warp's
            coefficients (rows 0..n-1, n..2n-1, 2n..3n-1).
        tool_a0, tool_a1: With tool acceleration limits, the tool's acceleration vectors'
            A0 = P1 s2 + P2 s1^2 and A1 = P1 s1 over their target limits, each (b, 3, n) for
            b bounds; None without. (Tool speeds are in ``v0_max``.)
    """

    t: FloatArray
    v0: FloatArray
    v0_max: FloatArray
    a0_a: FloatArray
    a1_a: FloatArray
    j0_j: FloatArray
    a0_j: FloatArray
    a1_j: FloatArray
    basis: csr_matrix
    tool_a0: FloatArray | None = None
    tool_a1: FloatArray | None = None

    @classmethod
    def build(
        cls,
        law: BoxSmoothedLaw,
        warp: TimeWarp,
        evaluate: PathEvaluator,
        limits: tuple[FloatArray, FloatArray, FloatArray],
        target: float,
        extra_check_times: Callable[[BoxSmoothedLaw], FloatArray] | None,
        check_period: float,
        tool: ToolAlongPath | None = None,
    ) -> _CheckGrid:
        """The uniform grid, the law's kinks and the extra times, at ``target`` x limits."""
        v_lim, a_lim, j_lim = (np.asarray(m, dtype=float) * target for m in limits)
        n = max(2, int(np.ceil(law.duration / check_period)) + 1)
        jumps = [law.kinks()]
        if extra_check_times is not None:
            jumps.append(extra_check_times(law))
        # The jerk may jump at these times, and which piece a sample exactly there sees depends
        # on rounding (a kink at t0 + tau, a waypoint time found by Newton): each is sampled
        # JUMP_SIDE before and after instead, so that both one-sided values are checked.
        side = JUMP_SIDE * max(1.0, law.duration)
        parts = [np.linspace(0.0, law.duration, n), *(j - side for j in jumps),
                 *(j + side for j in jumps)]  # fmt: skip
        t = np.unique(np.clip(np.concatenate(parts), 0.0, law.duration))
        s, s1, s2, s3 = law(t)
        if tool is None:
            p1, p2, p3 = path_derivatives(evaluate, s, (1, 2, 3))  # (dof, n) each
        else:
            p0, p1, p2, p3 = path_derivatives(evaluate, s, (0, 1, 2, 3))
            terms = tool.terms_at(p0.T, p1.T, p2.T)
        a1 = p1 * s1
        a0 = p1 * s2 + p2 * s1**2
        j0 = p1 * s3 + 3.0 * p2 * (s1 * s2) + p3 * s1**3
        v_col, a_col, j_col = v_lim[:, None], a_lim[:, None], j_lim[:, None]
        v0 = np.abs(a1) / v_col
        # 4 basis functions per sample: one matrix-vector product per pass.
        index, values, d1, d2 = warp.basis(t)
        columns = np.tile((index[:, None] + np.arange(4)).ravel(), 3)
        indptr = np.arange(0, 12 * t.size + 1, 4)
        basis = csr_matrix((np.concatenate([values.ravel(), d1.ravel(), d2.ravel()]), columns,
                            indptr), shape=(3 * t.size, warp.coef.size))  # fmt: skip
        v0_max = v0.max(axis=0)
        tool_a0 = tool_a1 = None
        if tool is not None:
            speed_bound = tool.speed_limit(s) * target
            v0_max = np.maximum(v0_max, np.linalg.norm(terms.p1, axis=1) * s1 / speed_bound)
            if tool.tool.angular_speed is not None:
                rate = np.linalg.norm(terms.w1, axis=1) * s1
                v0_max = np.maximum(v0_max, rate / (tool.tool.angular_speed * target))
            bounds = tool.norm_bounds(terms)
            if bounds:
                tool_a0 = np.stack([(b.a * s2[:, None] + b.b * (s1**2)[:, None]).T
                                    / (b.limit * target) for b in bounds])  # fmt: skip
                tool_a1 = np.stack([(b.a * s1[:, None]).T / (b.limit * target) for b in bounds])
        return cls(t=t, v0=v0, v0_max=v0_max, a0_a=a0 / a_col, a1_a=a1 / a_col,
                   j0_j=j0 / j_col, a0_j=a0 / j_col, a1_j=a1 / j_col, basis=basis,
                   tool_a0=tool_a0, tool_a1=tool_a1)  # fmt: skip

    def ratios(self, coef: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Returns k (n,) and the limit ratios (value / target limit) under warp coefficients
        ``coef``: the largest velocity ratio per sample (n,), and the acceleration and jerk
        ratios per joint (dof, n); with tool acceleration bounds, their ratios follow the
        joints' acceleration rows ((dof + b, n))."""
        k, dk, ddk = (self.basis @ coef).reshape(3, self.t.size)
        inv = 1.0 / k
        inv2 = inv * inv
        inv3 = inv2 * inv
        inv4 = inv3 * inv
        a_r = np.abs(self.a0_a * inv2 - self.a1_a * (dk * inv3))
        j_r = np.abs(self.j0_j * inv3 - self.a0_j * (3.0 * dk * inv4)
                     - self.a1_j * ((ddk - 3.0 * dk * dk * inv) * inv4))  # fmt: skip
        if self.tool_a0 is not None and self.tool_a1 is not None:
            tool = np.linalg.norm(self.tool_a0 * inv2 - self.tool_a1 * (dk * inv3), axis=1)
            a_r = np.vstack([a_r, tool])
        return k, self.v0_max * inv, a_r, j_r

    def combined(self, coef: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Returns the time-scaling factor that would bring each sample to its limits, and k."""
        k, v_r, a_r, j_r = self.ratios(coef)
        return np.maximum(v_r, np.maximum(np.sqrt(a_r.max(axis=0)),
                                          np.cbrt(j_r.max(axis=0)))), k  # fmt: skip


def _warp_passes(
    grid: _CheckGrid, warp: TimeWarp, max_iterations: int,
    deadline_check: Callable[[], None] | None,
) -> tuple[FloatArray, int]:  # fmt: skip
    """Raises the warp where the check grid exceeds a limit; keeps the best warp seen.

    A pass recomputes every sample: sparse products and whole-array arithmetic cost less than
    gathering the samples whose coefficients changed.

    Returns:
        The time-scaling factor per check sample under the kept warp (n,), and the passes made.
    """
    r, k_now = grid.combined(warp.coef)

    def finished_duration(r: FloatArray) -> float:
        """The duration once the uniform factor of the caller has been applied."""
        return warp.new_duration * max(1.0, float(r.max()))

    # The warp with the shortest finished duration seen so far: a pass may lengthen it.
    best = (finished_duration(r), warp.coef.copy(), r)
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
        warp.raise_to(grid.t[bad], k_now[bad] * r[bad] * 1.002, radius=radius)
        r, k_now = grid.combined(warp.coef)
        if finished_duration(r) < best[0]:
            best = (finished_duration(r), warp.coef.copy(), r)
    if not np.array_equal(warp.coef, best[1]):
        warp.set_coefficients(best[1])
        r = best[2]
    return r, iterations


def _refined_factor(
    grid: _CheckGrid,
    law: BoxSmoothedLaw,
    warp: TimeWarp,
    evaluate: PathEvaluator,
    ratios: tuple[FloatArray, FloatArray, FloatArray],
    limits: tuple[FloatArray, FloatArray, FloatArray],
    target: float,
    refine: int,
    refine_above: float,
) -> float | None:
    """The uniform warp factor that the check between grid samples asks for, or None.

    Every cell that comes near a limit is sampled again at ``refine`` points inside; a uniform
    time scaling (k times a constant divides velocity, acceleration and jerk by c, c^2, c^3
    exactly) then makes the largest ratio found there at most 1 - REFINE_MARGIN of the true
    limits. Per joint and cell: a joint is sampled again inside a cell when one of its ratios
    (``ratios``: velocity, acceleration, jerk over the target limits, each (dof, n)) at either
    end exceeds refine_above (a joint below that at both ends is trusted as in an unrefined
    cell); the law and the warp are evaluated once per inner point.
    """
    t = grid.t
    rv, ra, rj = ratios
    joint_near = np.maximum(rv, np.maximum(ra, rj)) * target  # (dof, n)
    pair_near = np.maximum(joint_near[:, :-1], joint_near[:, 1:]) > refine_above
    cells = np.flatnonzero(pair_near.any(axis=0))
    if not cells.size:
        return None
    frac = np.arange(1, refine) / refine
    inside = (t[cells, None] + np.diff(t)[cells, None] * frac).ravel()
    s_in, sd, sdd, sddd = warped_path_derivatives(law, warp, inside)
    joints, points = np.nonzero(np.repeat(pair_near[:, cells], refine - 1, axis=1))
    q1, q2, q3 = path_joint_derivatives(evaluate, s_in, points, joints)
    sd, sdd, sddd = sd[points], sdd[points], sddd[points]
    qd = q1 * sd
    qdd = q1 * sdd + q2 * sd**2
    qddd = q1 * sddd + 3.0 * q2 * (sd * sdd) + q3 * sd**3
    v_true, a_true, j_true = (np.asarray(m, dtype=float)[joints] for m in limits)
    worst = max(np.max(np.abs(qd) / v_true), np.sqrt(np.max(np.abs(qdd) / a_true)),
                np.cbrt(np.max(np.abs(qddd) / j_true)),
                float(np.max(joint_near)) ** (1.0 / 3.0))  # fmt: skip
    if not worst > 1.0 - REFINE_MARGIN:
        return None
    logger.debug("jerk-limited law: refined check, uniform factor %.6f", worst)
    return worst / (1.0 - REFINE_MARGIN)
