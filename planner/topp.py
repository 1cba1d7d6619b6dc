"""Time-optimal path parameterisation under joint velocity and acceleration limits (TOPP-RA).

This is the only module that imports :mod:`toppra`; its types and errors never leave it.
The path is given as a callable, so the caller owns the geometry (see :mod:`planner.timing`).

Besides the joint limits it takes path-parameter-wise bounds that toppra's Python package has
no constraint for: a first-order bound on (ds/dt)^2 (a tool speed limit) and second-order
bounds on the norm of a 3-vector a u + b x (a tool acceleration limit), see
:mod:`planner.tool_limits`. They enter the same seidel LPs as constraints of their own
(:class:`_SquaredSpeedBound`, :class:`_NormConstraint`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from functools import lru_cache

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
import toppra.interpolator
from toppra.constants import MAX_TRIES, SMALL, TINY
from toppra.solverwrapper.cy_seidel_solverwrapper import seidelWrapper

from planner.tool_limits import NormBound
from planner.types import DeadlineExceeded, FloatArray, TimingError, check_deadline

logger = logging.getLogger(__name__)

PathEvaluator = Callable[[FloatArray, int], FloatArray]
"""``evaluate(s, order)``: the path's ``order``-th derivative at path parameters ``s``, shape
(n,) -> (n, dof)."""


class _CallablePath(toppra.interpolator.AbstractGeometricPath):
    """Adapts :data:`PathEvaluator` to toppra's geometric-path interface."""

    def __init__(self, evaluate: PathEvaluator, length: float, dof: int) -> None:
        self._evaluate, self._length, self._dof = evaluate, length, dof

    def __call__(self, path_positions, order=0):  # noqa: D102 (toppra's interface)
        s = np.atleast_1d(np.asarray(path_positions, dtype=float))
        out = self._evaluate(s, order)
        return out if np.ndim(path_positions) else out[0]

    @property
    def dof(self) -> int:  # noqa: D102
        return self._dof

    @property
    def path_interval(self) -> FloatArray:  # noqa: D102
        return np.array([0.0, self._length])


@lru_cache(maxsize=64)
def _constraints(v_max: tuple[float, ...], a_max: tuple[float, ...]) -> tuple[object, object]:
    """Returns toppra's joint velocity and acceleration constraints for these limits.

    Cached: the constructors format their limits into a description string (about 1 ms per
    plan), and the objects hold nothing but the limits (toppra recomputes everything that
    depends on the path in ``compute_constraint_params``).
    """
    return (
        toppra.constraint.JointVelocityConstraint(np.array(v_max)),
        toppra.constraint.JointAccelerationConstraint(np.array(a_max)),
    )


POLYGON_SIDES = 16
"""Facets of the polygon that replaces a norm bound |a u + b x| <= limit (see
:class:`_NormConstraint`): at most 1 - cos(pi / 16) = 1.9 % conservative."""


class _SquaredSpeedBound(toppra.constraint.LinearConstraint):
    """x = (ds/dt)^2 <= x_max at each gridpoint: a first-order bound, as a joint velocity
    limit is one."""

    def __init__(self, x_max: FloatArray) -> None:
        super().__init__()
        self._x_max = x_max
        self._format_string = "    Bound on the squared path speed\n"

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):  # noqa: D102
        if self._x_max.shape != (len(gridpoints),):
            raise ValueError("the speed bound does not match the gridpoints")
        xbound = np.column_stack([np.zeros(len(gridpoints)), self._x_max])
        return None, None, None, None, None, None, xbound


class _NormConstraint(toppra.constraint.LinearConstraint):
    """|a_i u + b_i x| <= limit at each gridpoint i, a_i and b_i 3-vectors.

    The vector a_i u + b_i x lies in the plane spanned by a_i and b_i whatever (u, x) are, so
    the bound is a disc in that plane; in orthonormal coordinates of the plane (e1 along a_i)
    it is replaced by the regular polygon of :data:`POLYGON_SIDES` facets inscribed in the
    disc: rows n_k . v <= limit cos(pi / K), n_k = (cos 2 pi k / K, sin 2 pi k / K). Every
    point of the polygon lies in the disc (no violation), and the polygon holds the disc of
    radius limit cos(pi / K) (so at most 1.9 % of the limit is given away, in the directions
    of its vertices). A polyhedron in 3-D (a box: |v_j| <= limit / sqrt(3), 42 % given away)
    would be far more conservative. Interpolation discretisation, as toppra's joint
    acceleration constraint: each stage's (u, x) is also checked at the next gridpoint.
    """

    def __init__(self, bound: NormBound) -> None:
        super().__init__()
        self.set_discretization_type(toppra.constraint.DiscretizationType.Interpolation)
        self.identical = True
        self._bound = bound
        self._format_string = f"    Norm bound {bound.name} <= {bound.limit:g}\n"

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):  # noqa: D102
        a, b = self._bound.a, self._bound.b
        if a.shape != (len(gridpoints), 3) or b.shape != a.shape:
            raise ValueError("the norm bound does not match the gridpoints")
        a2, b2 = _plane_coordinates(a, b)
        angle = 2.0 * np.pi * np.arange(POLYGON_SIDES) / POLYGON_SIDES
        F = np.column_stack([np.cos(angle), np.sin(angle)])
        g = np.full(POLYGON_SIDES, self._bound.limit * np.cos(np.pi / POLYGON_SIDES))
        return toppra.constraint.canlinear_colloc_to_interpolate(
            a2, b2, np.zeros_like(a2), F, g, None, None, np.asarray(gridpoints), identical=True
        )


def _plane_coordinates(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Coordinates of a and b (n, 3) in an orthonormal basis of their span, each (n, 2).

    e1 = a / |a| (or b / |b| where a = 0), e2 along b's part orthogonal to e1: an isometry of
    the span, so |a u + b x| is the norm of the 2-D coordinates.
    """
    na = np.linalg.norm(a, axis=1)
    nb = np.linalg.norm(b, axis=1)
    use_a = na > 0.0
    e1 = np.zeros_like(a)
    e1[use_a] = a[use_a] / na[use_a, None]
    use_b = ~use_a & (nb > 0.0)
    e1[use_b] = b[use_b] / nb[use_b, None]
    a1, b1 = np.einsum("ij,ij->i", a, e1), np.einsum("ij,ij->i", b, e1)
    a_perp = np.linalg.norm(a - a1[:, None] * e1, axis=1)
    b_perp = np.linalg.norm(b - b1[:, None] * e1, axis=1)
    return np.column_stack([a1, a_perp]), np.column_stack([b1, b_perp])


def max_path_speed_squared(
    gridpoints: FloatArray,
    evaluate: PathEvaluator,
    v_max: FloatArray,
    a_max: FloatArray,
    *,
    x_max: FloatArray | None = None,
    norm_bounds: tuple[NormBound, ...] = (),
    deadline: float | None = None,
) -> FloatArray:
    """Returns TOPP-RA's time-optimal squared path speed at each gridpoint.

    The problem is rest to rest: the result is 0 at both ends. Between gridpoints the path
    acceleration is constant (TOPP-RA's discretisation, the ``ParametrizeConstAccel`` time law).

    Args:
        gridpoints: Path parameters, shape (N + 1,), strictly increasing, from 0 to the path
            length [rad of chord length].
        evaluate: The path, see :data:`PathEvaluator`.
        v_max: Symmetric joint velocity limits, shape (dof,) [rad/s].
        a_max: Symmetric joint acceleration limits, shape (dof,) [rad/s^2].
        x_max: A bound on x = (ds/dt)^2 at each gridpoint, shape (N + 1,), > 0, inf: none
            (a tool speed limit); None: none.
        norm_bounds: Second-order bounds |a u + b x| <= limit, a and b (N + 1, 3) at the
            gridpoints (tool acceleration limits); replaced by inscribed polygons, see
            :class:`_NormConstraint`.
        deadline: Absolute ``time.monotonic()``, or None: checked every
            :data:`DEADLINE_EVERY` stages of each pass.

    Returns:
        x = (ds/dt)^2 at each gridpoint, shape (N + 1,) [1/s^2 in path units], x >= 0.

    Raises:
        TimingError: stage "toppra", when the problem is infeasible or toppra rejects it.
        DeadlineExceeded: stage "toppra", once ``deadline`` has passed.
    """
    v_max = np.asarray(v_max, dtype=float)
    a_max = np.asarray(a_max, dtype=float)
    path = _CallablePath(evaluate, float(gridpoints[-1]), v_max.shape[0])
    try:
        constraints = list(_constraints(tuple(v_max.tolist()), tuple(a_max.tolist())))
        if x_max is not None:
            constraints.append(_SquaredSpeedBound(np.asarray(x_max, dtype=float)))
        constraints.extend(_NormConstraint(bound) for bound in norm_bounds)
        grid = np.array(gridpoints, dtype=float)
        # toppra's checks of the gridpoints (ParameterizationAlgorithm.__init__).
        if grid[0] != 0.0:
            raise ValueError("Invalid manually supplied gridpoints.")
        if np.any(np.diff(grid) <= 0.0):
            raise ValueError("Bad input gridpoints.")
        # What toppra.algorithm.TOPPRA(..., solver_wrapper="seidel") builds; the passes below
        # are its compute_parameterization(0, 0) (see _time_optimal_speed).
        solver = seidelWrapper(constraints, path, grid, solve_lp1d=True)
        sd = _time_optimal_speed(solver, grid.shape[0] - 1, deadline)
    except DeadlineExceeded:  # a ValueError too (PlanningError), but not toppra's
        raise
    except (ValueError, ArithmeticError, AssertionError, toppra.exceptions.ToppraError) as err:
        raise TimingError("toppra", f"toppra rejected the path: {err}") from err
    if sd is None or not np.all(np.isfinite(sd)):
        # toppra reports an infeasible problem (FailUncontrollable) by None and a log line only.
        raise TimingError("toppra", "the path is not controllable within the limits")
    sd = np.asarray(sd, dtype=float)
    if np.any(sd[1:-1] <= 0.0):
        # A stop inside the path: only reachable with a zero (or non-finite) limit.
        raise TimingError("toppra", "the time-optimal path speed vanishes inside the path")
    return np.maximum(sd, 0.0) ** 2


DEADLINE_EVERY = 1000
"""Stages of a TOPP-RA pass between two deadline checks (about 10 ms)."""


def _time_optimal_speed(solver: seidelWrapper, N: int,
                        deadline: float | None = None) -> FloatArray | None:  # fmt: skip
    """toppra's ``TOPPRA.compute_parameterization(0.0, 0.0)``, returning its path speeds sd.

    The same solver calls with the same arguments in the same order, and the same arithmetic
    between them, as toppra 0.6.10's ``ReachabilityAlgorithm.compute_controllable_sets``,
    ``compute_parameterization`` and ``TOPPRA._forward_step`` (pinned in pyproject.toml), so
    the result is bit for bit toppra's (``tests/planner/test_timing.py`` compares them); only
    toppra's per-stage Python overhead (array allocations, NaN checks, logging calls), about
    two thirds of its run time on 300 gridpoints, is left out.

    The deadline is checked every :data:`DEADLINE_EVERY` stages of each pass (not at the
    first: a path of fewer stages makes no check here).

    Returns:
        sd, shape (N + 1,), or None where toppra returns None (the path is not controllable
        from rest to rest, or the controllable sets could not be computed).
    """
    solve = solver.solve_stagewise_optim
    nan = np.nan
    # Controllable sets, backwards from K[N] = [0, 0] (rest at the end).
    K = np.zeros((N + 1, 2))
    g_upper = np.array([1e-9, -1.0])
    g_lower = -g_upper
    solver.setup_solver()
    lo, hi = 0.0, 0.0
    for i in range(N - 1, -1, -1):
        if (N - i) % DEADLINE_EVERY == 0:
            check_deadline(deadline, "toppra")
        x_upper = solve(i, None, g_upper, nan, nan, lo, hi)[1]
        x_lower = solve(i, None, g_lower, nan, nan, lo, hi)[1]
        if x_lower < 0:
            x_lower = 0.0
        K[i, 0], K[i, 1] = x_lower, x_upper
        lo, hi = K[i, 0], K[i, 1]
        if lo != lo or hi != hi:  # NaN: toppra logs and returns K, then fails
            return None
    solver.close_solver()
    x_start = 0.0
    if x_start + SMALL < K[0, 0] or K[0, 1] + SMALL < x_start:
        return None
    deltas = solver.get_deltas()
    xs = np.zeros(N + 1)
    xs[0] = x_start
    tries = 0
    solver.setup_solver()
    g = np.array([0.0, -1.0])
    i = 0
    while i < N:
        if i % DEADLINE_EVERY == DEADLINE_EVERY - 1:
            check_deadline(deadline, "toppra")
        x = xs[i]
        if x != x:
            optim_u = nan
        else:
            g[0] = -2 * deltas[i]
            optim_u = solve(i, None, g, x, x, K[i + 1, 0], K[i + 1, 1])[0]
        if optim_u != optim_u:
            # toppra: the next set became slightly infeasible numerically; lower x[i] a little.
            if tries < MAX_TRIES:
                xs[i] = max(xs[i] - TINY, 0.999 * xs[i])
                tries += 1
            else:
                xs[i + 1 :] = nan
                break
        else:
            tries = 0
            x_next = xs[i] + 2 * deltas[i] * optim_u
            x_next = max(x_next - TINY, 0.9999 * x_next)
            xs[i + 1] = min(K[i + 1, 1], max(K[i + 1, 0], x_next))
            i += 1
    solver.close_solver()
    return np.sqrt(xs)
