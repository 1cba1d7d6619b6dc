"""A smooth local slow-down of a time law: t -> t'(t), dt'/dt = k(t) >= 1, k a cubic B-spline.

Where a time law exceeds a limit by a factor r (in the time-scaling sense: velocity ~ 1/k,
acceleration ~ 1/k^2, jerk ~ 1/k^3), :mod:`planner.time_law` raises k there.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d

from planner.smoothed_law import BoxSmoothedLaw
from planner.types import FloatArray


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
