"""TOPP-RA's constant-acceleration time law averaged over a sliding window: a bounded path jerk.

The averaged law's path jerk is (sdd(t) - sdd(t - tau)) / tau, so it is bounded, and it keeps
every property of the input: it stays on the path, is monotone, and starts and ends at rest. For
a single joint and tau = a_max / j_max this is exactly the time-optimal jerk-limited S-curve of a
trapezoidal velocity profile.
"""

from __future__ import annotations

import numpy as np

from planner.types import FloatArray, TimingError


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
            TimingError: stage "jerk" if the input law stops inside the path.
        """
        sd = np.sqrt(np.maximum(x, 0.0))
        ds = np.diff(gridpoints)
        speed_sum = sd[:-1] + sd[1:]
        if np.any(speed_sum <= 0.0):
            raise TimingError("jerk", "the time-optimal law stops inside the path")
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


def jerk_bounded_speeds(
    p1: FloatArray, p2: FloatArray, p3: FloatArray, ds: FloatArray, x: FloatArray,
    a_max: FloatArray, j_max: FloatArray,
) -> FloatArray:
    """TOPP-RA's squared path speeds lowered where the path's third derivative alone would
    exceed a jerk limit, kept reachable under the acceleration limits.

    TOPP-RA bounds velocity and acceleration only. Where the joint path turns sharply over a
    short stretch (a small blended corner), its law keeps a speed at which the jerk term
    p3 sd^3 is orders of magnitude beyond the limit, on a dip shorter than the time warp's
    knot spacing: the warp could only slow down a stretch several knots wide (or the whole
    path). So the seed's speed is capped at ``sd <= min_i (j_i / |p3_i|)^(1/3)`` first, and
    the capped profile is made reachable again by TOPP-RA's discretisation (path acceleration
    u constant on each interval, the joint acceleration constraints ``|p1 u + p2 x| <= a`` at
    its start): a backward pass that brakes into every lowered point, then a forward pass
    that accelerates out of it. The result is at most ``x`` everywhere, so velocity limits
    (and tool speed bounds) still hold; the warp checks every limit afterwards as before.

    Args:
        p1, p2, p3: Path derivatives at the gridpoints, each shape (N + 1, dof).
        ds: Gridpoint spacing, shape (N,).
        x: TOPP-RA's squared path speeds, shape (N + 1,), 0 at both ends.
        a_max, j_max: Joint limits, shape (dof,) [rad/s^2, rad/s^3].

    Returns:
        The squared path speeds, shape (N + 1,), positive inside, 0 at both ends.
    """
    with np.errstate(divide="ignore"):
        cap = np.min((np.asarray(j_max, dtype=float) / np.abs(p3)) ** (2.0 / 3.0), axis=1)
    if not np.any(cap < x):
        return x
    y = np.minimum(x, cap)
    a_max = np.asarray(a_max, dtype=float)
    # Per gridpoint and joint, -a <= p1 u + p2 x <= a reads u >= c + d x and u <= -c + e x
    # (for p1 != 0), with c = -a / |p1|, d = -sign(p1) p2 / |p1| = e.
    moving = np.abs(p1) > 1e-12
    inv = np.where(moving, 1.0 / np.where(moving, np.abs(p1), 1.0), 0.0)
    c = -a_max * inv
    d = -np.sign(p1) * p2 * inv
    for k in range(y.size - 2, -1, -1):
        # Braking from k to k + 1: y_{k+1} - y_k >= 2 ds (c + d y_k) for every joint.
        den = 1.0 + 2.0 * ds[k] * d[k]
        binding = moving[k] & (den > 0.0)
        if binding.any():
            bound = (y[k + 1] - 2.0 * ds[k] * c[k][binding]) / den[binding]
            y[k] = min(y[k], float(bound.min()))
    for k in range(y.size - 1):
        # Accelerating from k to k + 1: y_{k+1} <= y_k + 2 ds (-c + d y_k).
        if moving[k].any():
            u_hi = float(np.min((-c[k] + d[k] * y[k])[moving[k]]))
            y[k + 1] = min(y[k + 1], max(y[k] + 2.0 * ds[k] * u_hi, 0.0))
    y[0] = y[-1] = 0.0
    if np.any(y[:-1] + y[1:] <= 0.0):
        return x  # pragma: no cover (the forward pass leaves 0 with a positive acceleration)
    return y
