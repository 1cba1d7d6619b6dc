"""Time-optimal path parameterisation under joint velocity and acceleration limits (TOPP-RA).

This is the only module that imports :mod:`toppra`; its types and errors never leave it.
The path is given as a callable, so the caller owns the geometry (see :mod:`planner.timing`).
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

from planner.types import FloatArray, TimingError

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


def max_path_speed_squared(
    gridpoints: FloatArray,
    evaluate: PathEvaluator,
    v_max: FloatArray,
    a_max: FloatArray,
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

    Returns:
        x = (ds/dt)^2 at each gridpoint, shape (N + 1,) [1/s^2 in path units], x >= 0.

    Raises:
        TimingError: stage "toppra", when the problem is infeasible or toppra rejects it.
    """
    v_max = np.asarray(v_max, dtype=float)
    a_max = np.asarray(a_max, dtype=float)
    path = _CallablePath(evaluate, float(gridpoints[-1]), v_max.shape[0])
    try:
        constraints = list(_constraints(tuple(v_max.tolist()), tuple(a_max.tolist())))
        instance = toppra.algorithm.TOPPRA(
            constraints, path, gridpoints=gridpoints, solver_wrapper="seidel",
            parametrizer="ParametrizeConstAccel",
        )
        _, sd, _ = instance.compute_parameterization(0.0, 0.0)[:3]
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
