"""The step costs of branch selection, defined once: their names (:data:`Cost`, from which the
request schema's ``branch.cost`` takes its Literal), their functions and their descriptions.

Pure functions on arrays: the cost of joint steps ``dq`` (..., 6) [rad] and of a joint path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from .types import FloatArray

#: The "time" cost adds this fraction of sum_j |dq_j| / v_max_j to break ties between steps whose
#: slowest joint is the same (otherwise the other joints could wander at no cost).
TIE_BREAK = 1e-3


def _time_cost(d: list[FloatArray], v_max: FloatArray, weights: FloatArray) -> FloatArray:
    """the slowest joint's time, max_j |dq_j| / v_max_j (plus 1e-3 of the sum to break ties)"""
    t = d[0] / v_max[0]
    top, total = t, t
    for j in range(1, len(d)):
        t = d[j] / v_max[j]
        top = np.maximum(top, t)
        total = total + t
    return top + TIE_BREAK * total


def _l2_cost(d: list[FloatArray], v_max: FloatArray, weights: FloatArray) -> FloatArray:
    """the weighted joint distance, sqrt(sum_j w_j dq_j^2), with the weights of the request"""
    total = weights[0] * d[0] * d[0]
    for j in range(1, len(d)):
        total = total + weights[j] * d[j] * d[j]
    return np.sqrt(total)


#: The names of the branch-selection costs: the request schema (``branch.cost``), the options
#: type and :func:`planner.plan` take them from here. A new cost is a name here and a function
#: in :data:`_COST_FUNCTIONS`, nothing else.
Cost = Literal["time", "l2"]

#: Each cost from the joints' |dq_j| as separate arrays (joint by joint, so that no reduction
#: runs along a short last axis, numpy's slowest case; sums accumulate in joint order, as
#: numpy's reduction over six values does, so the costs are bit for bit those of a reduction),
#: the velocity limits (6,) and the weights (6,).
_COST_FUNCTIONS: dict[str, Callable[[list[FloatArray], FloatArray, FloatArray], FloatArray]] = {
    "time": _time_cost,
    "l2": _l2_cost,
}
COSTS: tuple[str, ...] = get_args(Cost)
assert set(COSTS) == set(_COST_FUNCTIONS), "every cost name needs its function"


def cost_descriptions() -> str:
    """One line per cost for documentation: ``"time": the slowest joint's time ...``."""
    return "; ".join(f'"{name}": {(_COST_FUNCTIONS[name].__doc__ or "").strip()}'
                     for name in COSTS)  # fmt: skip


def step_cost(
    dq: ArrayLike, v_max: ArrayLike, *, cost: str = "time", weights: ArrayLike | None = None
) -> FloatArray:
    """Cost of joint steps, shape (...,), for steps ``dq`` of shape (..., 6) [rad].

    Args:
        dq: Joint steps [rad].
        v_max: Velocity limits, shape (6,) [rad/s]; the "time" cost is the slowest joint's time.
        cost: One of :data:`COSTS`: "time": ``max_j |dq_j| / v_max_j`` plus :data:`TIE_BREAK`
            times the sum; "l2": ``sqrt(sum_j w_j dq_j^2)``.
        weights: Per-joint weights of "l2", shape (6,); ones if None.

    Raises:
        ValueError: an unknown cost.
    """
    d = np.abs(np.asarray(dq, dtype=np.float64))
    return joint_cost([d[..., j] for j in range(d.shape[-1])], v_max, weights, cost)


def joint_cost(d: list[FloatArray], v_max: ArrayLike, weights: ArrayLike | None, cost: str
               ) -> FloatArray:  # fmt: skip
    """:func:`step_cost` from the joints' |dq_j| as separate arrays."""
    fn = _COST_FUNCTIONS.get(cost)
    if fn is None:
        raise ValueError(f"unknown cost {cost!r}; expected one of {list(COSTS)}")
    n = len(d)
    vm = np.broadcast_to(np.asarray(v_max, dtype=np.float64), (n,))
    w = np.broadcast_to(np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64),
                        (n,))  # fmt: skip
    return fn(d, vm, w)


def path_cost(
    qs: ArrayLike,
    v_max: ArrayLike,
    *,
    start: ArrayLike | None = None,
    cost: str = "time",
    weights: ArrayLike | None = None,
) -> float:
    """Total step cost of a joint path, shape (n, 6) [rad], from ``start`` (6,) when given."""
    q = np.asarray(qs, dtype=np.float64)
    if start is not None:
        q = np.concatenate([np.asarray(start, dtype=np.float64)[None], q])
    return float(step_cost(np.diff(q, axis=0), v_max, cost=cost, weights=weights).sum())

