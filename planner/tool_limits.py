"""Limits on the tool's Cartesian motion along a joint path, and the tool speed a plan reached.

A joint path p(s) (:mod:`planner.joint_path`) moves the tool through the poses FK(p(s)). With
the path speed sd = ds/dt and u = d2s/dt2, the tool point's velocity and acceleration are

    v = P1 sd,        a = P1 u + P2 sd^2,

P1 = d/ds pos(FK(p(s))) and P2 = d2/ds2 pos(FK(p(s))), each (3,) [m per unit s]; the tool's
angular velocity and acceleration (base frame) are the same with W1 = vee(R' R^T) and
W2 = d W1/ds = vee(skew(R'' R^T)) (R' R'^T is symmetric). So:

- a speed limit is a bound on x = sd^2 per path parameter, x <= (v_max / |P1|)^2, the same kind
  of bound as a joint velocity limit (TOPP-RA's first-order constraint);
- an acceleration limit |P1 u + P2 x| <= a_max is a second-order constraint in (u, x); a bound
  on a norm is not linear, and :mod:`planner.topp` replaces it by a polygon inscribed in the
  circle in the plane of P1 and P2 (exact where |a| points at a facet's middle, at most
  1 - cos(pi / sides) conservative, 1.9 % with 16 sides).

P1, P2, W1, W2 come from the FK callable alone, by a 5-point stencil along the second-order
Taylor curve q(e) = p(s) + e p'(s) + e^2/2 p''(s), whose first two derivatives at e = 0 are the
path's (so the stencil never leaves the path's end, nor straddles a knot where p''' jumps);
its error is O(h^4) plus rounding of about 1e-16 / h^2 relative (h = :data:`STENCIL_STEP`).
Where only speeds are limited, a central difference (2 FK calls instead of 5) gives P1, W1.

:class:`ToolConstraint` is what a caller gives :func:`planner.timing.time_parameterize`;
:class:`ToolAlongPath` is it bound to one path (the per-interval speed limit at every path
parameter); :func:`segment_speeds` reports the tool speed a timed path reached per request
segment and what held it below the request.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from planner.joint_path import PathEvaluator, path_derivatives
from planner.process import Process, SegmentSpeed
from planner.types import FloatArray, InvalidRequest, Limits

if TYPE_CHECKING:  # timing imports this module
    from planner.timing import TimedPath

ForwardKinematics = Callable[[FloatArray], FloatArray]
"""``fk(q)``: tool poses ``T_base_tool`` of joint vectors q, shape (k, 6) [rad] -> (k, 4, 4)
[m]; for example ``lambda q: hiika.forward_kinematics(robot, q)``."""

STENCIL_STEP = 1e-3
"""Step of the 5-point derivative stencil in path parameter (joint chord length) [rad]."""

FIRST_ORDER_STEP = 1e-5
"""Step of the central difference when only first derivatives are needed [rad]: error about
h^2 / 6 of the third derivative plus 1e-16 / h of rounding, 1e-11 relative."""

NEAR_PEAK = 0.9
""":func:`segment_speeds` looks for the limiting factor where the tool speed is at least this
fraction of the segment's peak."""

TOPP_FRACTION = 0.997
"""TOPP-RA holds the tool limits at this fraction of them: below the time law's check target
(0.998, :func:`planner.time_law.jerk_limited_law`), so that where TOPP-RA's law rides a tool
limit (a cruise at the requested speed) the check finds nothing to slow down."""

REACHED = 0.99
"""A requested speed counts as reached at this fraction of it."""

_TIE = 0.01
"""Utilisations within this of the highest count as equal; the first in
:data:`_LIMIT_ORDER` then wins."""


@dataclass(frozen=True)
class ToolConstraint:
    """Limits on the tool's motion along a joint path through waypoints qs (m, 6).

    Attributes:
        fk: The tool poses of joint vectors, see :data:`ForwardKinematics`.
        linear_speed: Tool point speed limit per waypoint interval (interval i joins qs[i] and
            qs[i + 1]), shape (m - 1,) [m/s], > 0; inf: none. None: none anywhere.
        angular_speed: Tool angular speed limit [rad/s], or None.
        linear_acceleration: Tool point acceleration limit (the norm) [m/s^2], or None.
        angular_acceleration: Tool angular acceleration limit (the norm) [rad/s^2], or None.

    Raises:
        InvalidRequest: a limit that is not > 0 (NaN, 0, negative, or an infinite scalar),
            located at ``("tool_limits", name)``.
    """

    fk: ForwardKinematics
    linear_speed: FloatArray | None = None
    angular_speed: float | None = None
    linear_acceleration: float | None = None
    angular_acceleration: float | None = None

    def __post_init__(self) -> None:
        if self.linear_speed is not None:
            v = np.array(self.linear_speed, dtype=np.float64).reshape(-1)
            bad = np.flatnonzero(~(v > 0.0))  # NaN too
            if bad.size:
                raise InvalidRequest(("tool_limits", "linear_speed"),
                                     f"tool linear speed of interval {int(bad[0])} must be > 0, "
                                     f"got {v[bad[0]]:g}")  # fmt: skip
            v.flags.writeable = False
            object.__setattr__(self, "linear_speed", v)
        for name in ("angular_speed", "linear_acceleration", "angular_acceleration"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise InvalidRequest(("tool_limits", name),
                                     f"tool_limits.{name} must be > 0, got {value:g}")  # fmt: skip

    @classmethod
    def from_process(
        cls, fk: ForwardKinematics, process: Process, interval_segment: ArrayLike
    ) -> ToolConstraint:
        """The constraint of a request's process on its sampled joint path.

        Args:
            fk: Tool poses of joint vectors, see :data:`ForwardKinematics`.
            process: The request's process (checked): per request segment ``speed``, and
                ``tool_limits``.
            interval_segment: The request segment of each interval between joint samples,
                shape (n - 1,) (int): ``SampledPath.segment[:-1]``.

        Returns:
            Per interval the smaller of its segment's speed and ``tool_limits.linear_speed``.
        """
        seg = np.asarray(interval_segment, dtype=np.int64)
        t = process.tool_limits
        linear = np.minimum(np.asarray(process.speed, dtype=np.float64)[seg],
                            math.inf if t.linear_speed is None else t.linear_speed)  # fmt: skip
        return cls(fk, linear, t.angular_speed, t.linear_acceleration, t.angular_acceleration)

    @property
    def limits_speed(self) -> bool:
        """Whether a speed (first-order) limit is set."""
        finite = self.linear_speed is not None and bool(np.isfinite(self.linear_speed).any())
        return finite or self.angular_speed is not None

    def along(self, evaluate: PathEvaluator, waypoint_s: FloatArray) -> ToolAlongPath:
        """This constraint on the path ``evaluate`` whose waypoints sit at ``waypoint_s`` (m,)."""
        return ToolAlongPath(self, evaluate, np.asarray(waypoint_s, dtype=np.float64))


def requested_speeds(process: Process) -> FloatArray:
    """The speed requested on each request segment, shape (m - 1,) [m/s]; inf: none.

    The smaller of the segment's ``speed`` and ``tool_limits.linear_speed``.
    """
    t = process.tool_limits.linear_speed
    return np.minimum(np.asarray(process.speed, dtype=np.float64)[:-1],
                      math.inf if t is None else t)  # fmt: skip


@dataclass(frozen=True)
class ToolTerms:
    """The tool's motion per unit path parameter at path parameters s (n,), each (n, 3).

    Attributes:
        p1, p2: First and second derivative of the tool point [m per unit s, per unit s^2].
        w1, w2: Angular velocity per unit s (base frame) and its derivative [rad per unit s,
            per unit s^2].
        p2 and w2 are zeros when made with ``second=False``, w1 and w2 with ``rotation=False``.
    """

    p1: FloatArray
    p2: FloatArray
    w1: FloatArray
    w2: FloatArray


def tool_terms(fk: ForwardKinematics, q: FloatArray, q1: FloatArray, q2: FloatArray, *,
               second: bool = True, rotation: bool = True) -> ToolTerms:  # fmt: skip
    """The tool's derivatives along a curve with joint derivatives q, q', q'' (each (n, 6)).

    A 5-point stencil on FK of the Taylor curve q + e q' + e^2/2 q'' (see the module text);
    with ``second=False`` a central difference for the first derivatives only.
    """
    n = q.shape[0]
    h = STENCIL_STEP if second else FIRST_ORDER_STEP
    steps = (np.array([-2.0, -1.0, 0.0, 1.0, 2.0]) if second else np.array([-1.0, 1.0])) * h
    curve = (q[None] + steps[:, None, None] * q1[None]
             + (0.5 * steps**2)[:, None, None] * q2[None])  # fmt: skip
    T = np.asarray(fk(curve.reshape(-1, q.shape[1])), dtype=np.float64)
    T = T.reshape(steps.size, n, 4, 4)[:, :, :3]  # the rows of R and of the position
    zeros = np.zeros((n, 3))
    d2: FloatArray | None = None
    if second:
        d1 = (T[0] - 8.0 * T[1] + 8.0 * T[3] - T[4]) / (12.0 * h)
        d2 = (-T[0] + 16.0 * T[1] - 30.0 * T[2] + 16.0 * T[3] - T[4]) / (12.0 * h * h)
        R = T[2, :, :, :3]
    else:
        d1 = (T[1] - T[0]) / (2.0 * h)
        R = 0.5 * (T[0, :, :, :3] + T[1, :, :, :3])  # to O(h^2), as the difference
    p2 = zeros if d2 is None else d2[:, :, 3]
    if not rotation:
        return ToolTerms(p1=d1[:, :, 3], p2=p2, w1=zeros, w2=zeros)
    Rt = np.swapaxes(R, 1, 2)
    w2 = zeros if d2 is None else _vee(d2[:, :, :3] @ Rt)
    return ToolTerms(p1=d1[:, :, 3], p2=p2, w1=_vee(d1[:, :, :3] @ Rt), w2=w2)


def _vee(M: FloatArray) -> FloatArray:
    """The axial vector of the skew part of M (n, 3, 3), shape (n, 3)."""
    return 0.5 * np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0],
                           M[:, 1, 0] - M[:, 0, 1]], axis=1)  # fmt: skip


@dataclass(frozen=True)
class NormBound:
    """A second-order bound |a u + b x| <= limit at each of n path parameters.

    Attributes:
        a, b: Shape (n, 3): the vector's coefficients of u = d2s/dt2 and x = (ds/dt)^2.
        limit: The bound on its norm.
        name: The tool limit it is ("linear_acceleration" or "angular_acceleration").
    """

    a: FloatArray
    b: FloatArray
    limit: float
    name: str


@dataclass(frozen=True)
class ToolAlongPath:
    """A :class:`ToolConstraint` on one joint path.

    Attributes:
        tool: The constraint.
        evaluate: The joint path p(s), see :data:`planner.joint_path.PathEvaluator`.
        waypoint_s: Path parameter of each waypoint qs[i], shape (m,), non-decreasing.
    """

    tool: ToolConstraint
    evaluate: PathEvaluator
    waypoint_s: FloatArray

    def terms(self, s: FloatArray) -> ToolTerms:
        """The tool's derivatives per unit path parameter at s (n,): those the limits need
        (second derivatives for acceleration limits, rotation for angular ones)."""
        q, q1, q2 = (x.T for x in path_derivatives(self.evaluate, np.asarray(s, float), (0, 1, 2)))
        return self.terms_at(q, q1, q2)

    def terms_at(self, q: FloatArray, q1: FloatArray, q2: FloatArray) -> ToolTerms:
        """:meth:`terms` from the path's value and first two derivatives there, each (n, 6)."""
        t = self.tool
        second = t.linear_acceleration is not None or t.angular_acceleration is not None
        rotation = t.angular_speed is not None or t.angular_acceleration is not None
        return tool_terms(t.fk, q, q1, q2, second=second, rotation=rotation)

    def speed_limit(self, s: FloatArray) -> FloatArray:
        """The tool point speed limit at path parameters s (n,) [m/s]; inf: none.

        At a waypoint the smaller limit of the intervals that meet there (of every interval
        of zero length there too).
        """
        s = np.asarray(s, dtype=np.float64)
        v = self.tool.linear_speed
        if v is None:
            return np.full(s.shape, np.inf)
        last = v.size - 1
        lo = np.clip(np.searchsorted(self.waypoint_s, s, side="left") - 1, 0, last)
        hi = np.clip(np.searchsorted(self.waypoint_s, s, side="right") - 1, 0, last)
        out = v[hi].copy()
        for j in np.flatnonzero(lo < hi):
            out[j] = v[lo[j] : hi[j] + 1].min()
        return out

    def boundaries(self) -> FloatArray:
        """Path parameters where the speed limit changes (inner waypoints), shape (k,)."""
        v = self.tool.linear_speed
        if v is None or v.size < 2:
            return np.zeros(0)
        change = np.flatnonzero(v[1:] != v[:-1]) + 1
        return np.unique(self.waypoint_s[change])

    def x_max(self, s: FloatArray, terms: ToolTerms, fraction: float = 1.0) -> FloatArray:
        """The first-order bound on (ds/dt)^2 at s (n,) from ``fraction`` of the speed limits;
        inf: none."""
        bound = np.full(np.shape(s), np.inf)
        with np.errstate(divide="ignore"):
            speed = np.linalg.norm(terms.p1, axis=1)
            bound = np.minimum(bound, (fraction * self.speed_limit(s) / speed) ** 2)
            if self.tool.angular_speed is not None:
                rate = np.linalg.norm(terms.w1, axis=1)
                bound = np.minimum(bound, (fraction * self.tool.angular_speed / rate) ** 2)
        return bound

    def norm_bounds(self, terms: ToolTerms, fraction: float = 1.0) -> list[NormBound]:
        """The second-order bounds of ``fraction`` of the acceleration limits at the samples
        of ``terms``."""
        out = []
        if self.tool.linear_acceleration is not None:
            out.append(NormBound(terms.p1, terms.p2, fraction * self.tool.linear_acceleration,
                                 "linear_acceleration"))  # fmt: skip
        if self.tool.angular_acceleration is not None:
            out.append(NormBound(terms.w1, terms.w2, fraction * self.tool.angular_acceleration,
                                 "angular_acceleration"))  # fmt: skip
        return out


_LIMIT_ORDER = ("velocity", "acceleration", "jerk", "linear_acceleration", "angular_speed",
                "angular_acceleration")  # fmt: skip


def segment_speeds(
    timed: TimedPath,
    fk: ForwardKinematics,
    interval_segment: ArrayLike,
    requested: ArrayLike,
    limits: Limits,
    *,
    tool: ToolConstraint | None = None,
    check_period: float = 1e-3,
) -> tuple[SegmentSpeed, ...]:
    """The tool speed a timed path reached on each request segment, and what held it back.

    The tool point speed is |d/dt pos(fk(q(t)))| from the exact joint state (FK's Jacobian
    along qd by a 5-point stencil), on a grid of ``check_period`` within each segment's time
    span (the times of its first and last joint waypoint). Where the peak is below
    :data:`REACHED` of the request, the limiting factor is looked for where the speed is at
    least :data:`NEAR_PEAK` of the peak: the joint limit (velocity, acceleration, jerk) or tool
    limit with the highest utilisation there.

    Args:
        timed: The timed path along the joint waypoints qs (m, 6) (from
            :func:`planner.timing.time_parameterize`), time 0 at its start.
        fk: Tool poses of joint vectors, see :data:`ForwardKinematics`.
        interval_segment: The request segment of each waypoint interval, shape (m - 1,)
            (int), non-decreasing, in [0, r).
        requested: The speed requested on each request segment, shape (r,) [m/s]; inf: none
            (:func:`requested_speeds`).
        limits: The joint limits the path was timed with.
        tool: The tool limits it was timed with (its acceleration and angular limits are
            candidates for the limiting factor), or None.
        check_period: Sample spacing [s].

    Returns:
        One :class:`SegmentSpeed` per request segment, in order; a segment of no duration
        reaches 0.
    """
    seg = np.asarray(interval_segment, dtype=np.int64)
    req = np.asarray(requested, dtype=np.float64)
    wt = np.asarray(timed.waypoint_times, dtype=np.float64)
    out = []
    for r in range(req.size):
        intervals = np.flatnonzero(seg == r)
        want = None if not np.isfinite(req[r]) else float(req[r])
        if intervals.size == 0 or wt[intervals[-1] + 1] <= wt[intervals[0]]:
            out.append(SegmentSpeed(r, want, 0.0, _limiter_if(want, 0.0, "velocity"), None))
            continue
        t0, t1 = float(wt[intervals[0]]), float(wt[intervals[-1] + 1])
        n = max(2, int(np.ceil((t1 - t0) / check_period)) + 1)
        t = np.linspace(t0, t1, n)
        q, qd, qdd, qddd = timed.evaluate(t)
        # Tool velocity and acceleration by the chain rule: the curve q + e qd + e^2/2 qdd has
        # the trajectory's first two time derivatives at e = 0.
        terms = tool_terms(fk, q, qd, qdd)
        speed = np.linalg.norm(terms.p1, axis=1)
        reached = float(speed.max())
        if want is None or reached >= REACHED * want:
            out.append(SegmentSpeed(r, want, reached))
            continue
        near = speed >= NEAR_PEAK * reached
        utilisation = _utilisation(near, qd, qdd, qddd, terms, limits, tool)
        best = max(u for u, _ in utilisation.values())
        for name in _LIMIT_ORDER:
            if name in utilisation and utilisation[name][0] >= best - _TIE:
                out.append(SegmentSpeed(r, want, reached, name, utilisation[name][1]))
                break
    return tuple(out)


def _limiter_if(want: float | None, reached: float, name: str) -> str | None:
    """``name`` when something was requested and not reached, else None."""
    return name if want is not None and reached < REACHED * want else None


def _utilisation(near: np.ndarray, qd: FloatArray, qdd: FloatArray, qddd: FloatArray,
                 terms: ToolTerms, limits: Limits, tool: ToolConstraint | None
                 ) -> dict[str, tuple[float, int | None]]:  # fmt: skip
    """Peak value / limit on the samples ``near`` (n,) of each limit: (utilisation, joint)."""
    out: dict[str, tuple[float, int | None]] = {}
    for name, values, lim in (("velocity", qd, limits.v_max), ("acceleration", qdd, limits.a_max),
                              ("jerk", qddd, limits.j_max)):  # fmt: skip
        per_joint = np.max(np.abs(values[near]) / np.asarray(lim, dtype=np.float64), axis=0)
        j = int(np.argmax(per_joint))
        out[name] = (float(per_joint[j]), j)
    if tool is not None:
        # Tool accelerations by the stencil's second derivative (the curve's second derivative
        # is the trajectory's acceleration at e = 0).
        for name, value, bound in (
            ("linear_acceleration", terms.p2, tool.linear_acceleration),
            ("angular_speed", terms.w1, tool.angular_speed),
            ("angular_acceleration", terms.w2, tool.angular_acceleration),
        ):
            if bound is not None:
                out[name] = (float(np.max(np.linalg.norm(value[near], axis=1)) / bound), None)
    return out
