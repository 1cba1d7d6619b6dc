"""A redundancy of the path resolved with the branch: one scalar value per sample (the rotation
about the tool's z axis for a tool symmetric about it; a joint's value for a 7-joint arm).

The value becomes a path variable chosen by the same global dynamic programming as the IK branch
(ROS-Industrial Descartes' axially symmetric points, Tesseract's tool-z sampler), then refined:

1. Sampling. Each sample gets a grid of values within its tolerance; every (sample, value) is
   solved in one IK batch.
2. Search. The candidates of all values of a sample form one rung of the ladder
   (:mod:`planner.ladder`, each candidate carrying its value and value index), compacted to the
   valid ones; :func:`planner.selection.select_dp` picks one per rung for the least time-like
   joint change, with edges only where the value changes by at most
   :attr:`ScalarRedundancy.max_change` (the short way round for a periodic value).
3. Refinement. The chosen values are a staircase on the grid. They are smoothed (a penalised
   least-squares, Whittaker smoothing of the unwrapped sequence, clipped to the tolerance), the
   IK is solved exactly at the smoothed values, and a sample keeps its smoothed value where the
   branch slot the search chose has an in-limit solution there (its grid value otherwise). The
   ordinary DP on this one-value-per-sample ladder confirms continuity and limits; if it fails,
   the staircase values are used (their poses are exact too). No pose is ever approximated:
   the IK is exact at whatever value a sample gets.

:class:`ScalarRedundancy` is what a redundancy provides; :class:`ToolRoll` is the rotation about
the tool's z axis, :func:`resolve_roll` its entry point for the plan. A 7-joint arm's redundancy
fits the same protocol: ``grid`` gives the values of the chosen joint within its limits (and a
window), ``period`` is None (a joint position does not wrap: its limits are in absolute
angles), ``max_change`` bounds the joint's step between samples, ``solve`` runs the 6-DOF IK of
the other joints with that joint fixed at each value (the 7-vector's other six joints are the
PathIK's q; the caller adds the fixed joint back), ``bounds`` are the joint's limits.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import NoReturn, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solveh_banded

from hiika import N_SLOTS, Robot

from .ik_along_path import (
    PathIK,
    raise_on_path,
    select_branches,
    solve_along_path,
)
from .ladder import Ladder, compact, expand_candidates
from .path import SampledPath, rot_z
from .selection import (
    NoSolution,
    OutsideLimits,
    Selection,
    SelectionError,
    ValueJump,
    ValueStep,
    select_dp,
)
from .types import FloatArray, Limits, PlanningError, PlanOptions

logger = logging.getLogger(__name__)


class ScalarRedundancy(Protocol):
    """A scalar redundancy parameter per path sample: what the generic resolution
    (:func:`resolve`) needs to know of it.

    Attributes:
        name: What the value is, for messages ("the rotation about the tool z axis").
        period: The value's period (2*pi for an angle that wraps), or None.
        max_change: The largest change of the value between neighbouring samples (the value's
            unit), > 0; the search's edges and the refined sequence keep within it.
    """

    name: str
    period: float | None
    max_change: float

    def grid(self) -> FloatArray:
        """The candidate values of every sample, shape (n, K), NaN-padded where a sample has
        fewer; each row holds only values within that sample's tolerance (the given value
        among them, where the tolerance is 0 the only one)."""
        ...

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """The lowest and highest value allowed at each sample, each shape (n,); -inf/inf
        where a periodic value is free over the whole period. For a periodic value the bounds
        hold modulo the period."""
        ...

    def solve(self, samples: NDArray[np.int64], values: FloatArray,
              group: NDArray[np.int64]) -> PathIK:  # fmt: skip
        """The IK at each (sample, value), in one batch, shape (N,) each; rows of one group
        are contiguous and in path order (singular rows are reseeded from their group's
        neighbours). Returns N rows, in the order given."""
        ...

    def format(self, value: float) -> str:
        """A value (or a change of it) for a person: "12.5 deg"."""
        ...

    def unreachable(self, sample: int) -> str:
        """Why nothing reaches the sample, as a phrase: "no rotation about the tool z axis
        within +-20 deg reaches the pose"."""
        ...


@dataclass(frozen=True)
class Resolution:
    """A redundancy resolved along the path.

    Attributes:
        values: The value per sample, shape (n,); continuous (unwrapped when periodic).
        ik: The IK of every sample at its value (N_SLOTS slots per sample).
        selection: The branch selection on ``ik`` (the ordinary ladder DP).
        refined: Whether the smoothed values were kept (False: the search's grid values).
    """

    values: FloatArray
    ik: PathIK
    selection: Selection
    refined: bool


@dataclass(frozen=True)
class RollGrid:
    """How the rotation about the tool axis is sampled and refined.

    Attributes:
        resolution: Largest spacing of the grid of rotations [rad] (about 10 deg: 36 values
            over the circle).
        window: Grid steps the rotation may change by between neighbouring samples (1 or 2).
        smoothing: Weight of the second differences in the smoothing of the chosen sequence
            (Whittaker's lambda, per sample^4); 0: the search's values are solved again
            unchanged.
    """

    resolution: float = math.radians(10.0)
    window: int = 1
    smoothing: float = 100.0


def sample_tolerance(path: SampledPath, tolerance: ArrayLike) -> FloatArray:
    """The tolerance of each sample from the request waypoints' tolerances.

    Args:
        path: The samples.
        tolerance: Per request waypoint, shape (m,) (e.g. ``Process.roll_tolerance`` [rad]).

    Returns:
        Shape (n,): a waypoint's sample takes its own tolerance (the smallest of merged
        duplicates), a sample between two waypoints the smaller of theirs.
    """
    tol = np.asarray(tolerance, dtype=np.float64)
    ws = path.waypoint_samples
    n = len(path)
    out = np.full(n, np.inf)
    # Between waypoint r and r + 1: the smaller of the two.
    for r in range(ws.shape[0] - 1):
        a, b = int(ws[r]), int(ws[r + 1])
        out[a + 1 : b] = np.minimum(out[a + 1 : b], min(tol[r], tol[r + 1]))
    np.minimum.at(out, ws, tol)
    out[~np.isfinite(out)] = tol.min() if tol.size else 0.0
    return out


class ToolRoll:
    """The rotation about the tool's z axis, free within a tolerance per sample.

    The targets are ``poses[i] @ RotZ(value)`` (as :attr:`SampledPath.targets`): the tool
    point and the direction of the tool z axis stay the path's.
    """

    name = "the rotation about the tool z axis"
    period: float | None = 2.0 * math.pi

    def __init__(self, robot: Robot, path: SampledPath, tolerance: ArrayLike, method: str,
                 grid: RollGrid = RollGrid()) -> None:  # noqa: B008 (a frozen dataclass)  # fmt: skip
        """The roll of ``path``'s samples within ``tolerance`` (n,) [rad], in [0, pi]."""
        tol = np.asarray(tolerance, dtype=np.float64)
        if tol.shape != (len(path),):
            raise ValueError(f"tolerance must have shape ({len(path)},), got {tol.shape}")
        if not (grid.resolution > 0.0 and grid.window >= 1):
            raise ValueError("the grid needs resolution > 0 and window >= 1")
        self.robot, self.path, self.method, self.options = robot, path, method, grid
        self.tolerance = np.clip(tol, 0.0, math.pi)
        self.max_change = grid.window * grid.resolution

    def grid(self) -> FloatArray:
        """Per sample: the whole circle at the resolution where the tolerance is pi (0 among
        the values), else evenly from -tolerance to +tolerance (both ends and 0 included)."""
        res = self.options.resolution
        full = self.tolerance >= math.pi - 1e-12
        k_full = max(int(math.ceil(2.0 * math.pi / res - 1e-9)), 1)
        half = np.ceil(self.tolerance / res - 1e-9).astype(np.int64)
        K = max(k_full if full.any() else 0, int((2 * half[~full] + 1).max(initial=1)))
        G = np.full((len(self.path), K), np.nan)
        circle = 2.0 * math.pi * np.arange(k_full) / k_full
        circle = np.where(circle > math.pi + 1e-12, circle - 2.0 * math.pi, circle)
        if full.any():
            G[full, :k_full] = np.sort(circle)
        for m in np.unique(half[~full]):
            rows = np.flatnonzero(~full & (half == m))
            if m == 0:
                G[rows, 0] = 0.0
                continue
            u = np.arange(-m, m + 1) / m  # (2m + 1,): -1 .. 1 with 0 exactly in the middle
            G[rows, : 2 * m + 1] = self.tolerance[rows, None] * u[None, :]
        return G

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """[-tolerance, +tolerance], unbounded where the roll is free."""
        free = self.tolerance >= math.pi - 1e-12
        return np.where(free, -np.inf, -self.tolerance), np.where(free, np.inf, self.tolerance)

    def targets(self, samples: NDArray[np.int64], values: FloatArray) -> FloatArray:
        """``poses[samples] @ RotZ(values)``, shape (N, 4, 4) [m]."""
        return self.path.poses[samples] @ rot_z(values)

    def solve(self, samples: NDArray[np.int64], values: FloatArray,
              group: NDArray[np.int64]) -> PathIK:  # fmt: skip
        """The IK of the turned poses, one batch (see :class:`ScalarRedundancy`)."""
        return solve_along_path(self.robot, self.targets(samples, values), self.method, group)

    def format(self, value: float) -> str:
        """An angle in degrees."""
        return f"{math.degrees(value):.3g} deg"

    def unreachable(self, sample: int) -> str:
        """"no rotation about the tool z axis within +-X deg reaches the pose"."""
        deg = math.degrees(float(self.tolerance[sample]))
        return f"no rotation about the tool z axis within +-{deg:.3g} deg reaches the pose"


def _whittaker(u: FloatArray, lam: float) -> FloatArray:
    """The sequence x minimising |x - u|^2 + lam |D2 x|^2 (second differences), shape (n,).

    (I + lam D2^T D2) is symmetric, positive definite and pentadiagonal: a banded solve.
    """
    n = u.shape[0]
    if n < 3 or lam <= 0.0:
        return u.copy()
    if n == 3:
        d2 = np.array([[1.0, -2.0, 1.0]])
        return np.asarray(np.linalg.solve(np.eye(3) + lam * (d2.T @ d2), u), dtype=np.float64)
    # Upper banded form of I + lam D2^T D2 (bandwidth 2), n >= 4.
    main = np.full(n, 6.0)
    main[[0, -1]], main[[1, -2]] = 1.0, 5.0
    off1 = np.full(n - 1, -4.0)
    off1[[0, -1]] = -2.0
    off2 = np.ones(n - 2)
    ab = np.zeros((3, n))
    ab[2] = 1.0 + lam * main
    ab[1, 1:] = lam * off1
    ab[0, 2:] = lam * off2
    return np.asarray(solveh_banded(ab, u), dtype=np.float64)


def _search_ladder(red: ScalarRedundancy, G: FloatArray, ik: PathIK, rows: NDArray[np.int64],
                   limits: Limits) -> Ladder:  # fmt: skip
    """The compacted ladder over every (sample, value), candidates carrying value and index.

    ``rows[i, k]`` is the row of ``ik`` solved at (sample i, value k), -1 where G is NaN.
    """
    n, K = G.shape
    have = rows >= 0
    r = np.where(have, rows, 0)
    q = np.where(have[..., None, None], ik.q[r], np.nan)  # (n, K, S, 6)
    exists = have[..., None] & ik.exists[r]
    within = have[..., None] & ik.within[r]
    singular = np.where(have[..., None], ik.singular[r], 0)
    # Reasons: the IK's reason at the value nearest the given one (for a sample with none).
    near = np.argmin(np.where(have, np.abs(G), np.inf), axis=1)
    reasons = tuple(ik.reasons[int(rows[i, near[i]])] for i in range(n))
    lad = expand_candidates(q.reshape(n, K * N_SLOTS, 6), exists.reshape(n, K * N_SLOTS),
                            within.reshape(n, K * N_SLOTS), limits.q_min, limits.q_max,
                            singular=singular.reshape(n, K * N_SLOTS), reasons=reasons)  # fmt: skip
    # Candidate c comes from "slot" c // P of the K * S slots: value index (c // P) // S.
    P = lad.q.shape[1] // (K * N_SLOTS)
    flat = np.arange(lad.q.shape[1]) // P
    vidx = np.where(lad.valid, (flat // N_SLOTS)[None, :], -1)
    value = np.where(lad.valid, G[np.arange(n)[:, None], np.maximum(vidx, 0)], np.nan)
    lad = Ladder(q=lad.q, valid=lad.valid, slot=np.where(lad.valid, lad.slot % N_SLOTS, -1),
                 singular=lad.singular, n_exist=lad.n_exist, n_within=lad.n_within,
                 reasons=lad.reasons, value=value, value_index=vidx.astype(np.int64))  # fmt: skip
    return compact(lad)


def _raise_search(err: SelectionError, red: ScalarRedundancy, lad: Ladder,
                  path: SampledPath) -> NoReturn:  # fmt: skip
    """The search's failure in the redundancy's words, placed on the request."""
    k = err.sample
    if isinstance(err, NoSolution):
        new: SelectionError = NoSolution(k, f"{red.unreachable(k)} (no IK solution: "
                                            f"{lad.reasons[k] or 'none found'})")  # fmt: skip
    elif isinstance(err, OutsideLimits):
        new = OutsideLimits(k, f"{red.unreachable(k)} ({int(lad.n_exist[k])} IK solution(s) "
                               f"over its values, none within the joint limits)")  # fmt: skip
    elif isinstance(err, ValueJump):
        new = ValueJump(k, f"{red.name} would have to change by {red.format(err.change)} "
                           f"between samples (at most {red.format(err.max_change)})",
                        change=err.change, max_change=err.max_change)  # fmt: skip
    else:
        new = err
    try:
        raise_on_path(new, path)
    except PlanningError as planning:
        planning.__cause__ = err
        raise


def _refined_values(red: ScalarRedundancy, stair: FloatArray, lam: float) -> FloatArray:
    """The staircase smoothed and clipped to the bounds, continuous (unwrapped if periodic)."""
    lo, hi = red.bounds()
    if red.period is None:
        u = stair
        x = _whittaker(u, lam)
        return np.clip(x, lo, hi)
    u = np.unwrap(stair, period=red.period)
    x = _whittaker(u, lam)
    shift = u - stair  # whole periods per sample
    return np.clip(x, lo + shift, hi + shift)


def resolve(red: ScalarRedundancy, path: SampledPath, limits: Limits, start: FloatArray | None,
            o: PlanOptions, *, smoothing: float = 100.0) -> Resolution:  # fmt: skip
    """The redundancy's value per sample chosen with the branch, then refined (see module).

    Args:
        red: The redundancy of ``path``'s samples.
        path: The samples (for the errors' places).
        limits: The plan's limits.
        start: Anchor configuration, shape (6,) [rad], or None.
        o: The plan's options (jump threshold, cost, weights).
        smoothing: Whittaker's lambda for the refinement (0: the grid values).

    Returns:
        The values, the IK at them and the branch selection.

    Raises:
        UnreachableWaypoint: a sample where no value within its tolerance has an in-limit IK
            solution, named by request waypoint and phrased by the redundancy.
        Discontinuity: no continuous sequence of values and branches.
    """
    G = red.grid()
    n, K = G.shape
    have = np.isfinite(G)
    # Rows value-major: each value's samples contiguous and in path order (a group).
    kk, ii = np.nonzero(have.T)
    rows = np.full((n, K), -1, dtype=np.int64)
    rows[ii, kk] = np.arange(ii.size)
    ik_all = red.solve(ii.astype(np.int64), G[ii, kk], kk.astype(np.int64))
    lad = _search_ladder(red, G, ik_all, rows, limits)
    step = ValueStep(red.max_change, red.period)
    # A sample no value reaches is a fact of the pose, whatever the path does before it: it is
    # named first (a joint jump on the way to it would otherwise hide it).
    empty = np.flatnonzero(~lad.valid.any(axis=1))
    if empty.size:
        k = int(empty[0])
        err: SelectionError = (NoSolution(k, "") if lad.n_exist[k] == 0
                               else OutsideLimits(k, ""))  # fmt: skip
        _raise_search(err, red, lad, path)
    try:
        sel = select_dp(lad, limits.v_max, start=start, jump_threshold=o.jump_threshold,
                        cost=o.cost, weights=np.asarray(o.weights), value_step=step)  # fmt: skip
    except SelectionError as failure:
        _raise_search(failure, red, lad, path)
    assert lad.value is not None and lad.value_index is not None
    at = np.arange(n)
    kidx = lad.value_index[at, sel.choice]
    stair_rows = rows[at, kidx]
    stair = G[at, kidx]
    stair_ik = ik_all.rows(stair_rows)
    stair_values = np.unwrap(stair, period=red.period) if red.period is not None else stair

    values = _refined_values(red, stair, smoothing)
    if smoothing > 0.0 and not np.array_equal(values, stair_values):
        refined = _refine(red, path, values, stair_values, stair_ik, sel, limits, start, o)
        if refined is not None:
            return refined
        logger.debug("%s: the smoothed values failed; the grid's are kept", red.name)
    try:
        selection = select_branches(stair_ik, limits, start, o, path)
    except PlanningError as err:  # the search's own candidates: cannot fail
        raise AssertionError("the staircase of the search is not selectable") from err
    return Resolution(stair_values, stair_ik, selection, refined=False)


def _refine(red: ScalarRedundancy, path: SampledPath, values: FloatArray, stair: FloatArray,
            stair_ik: PathIK, sel: Selection, limits: Limits, start: FloatArray | None,
            o: PlanOptions) -> Resolution | None:  # fmt: skip
    """The IK at the smoothed values, the search's branch kept; None if it does not hold."""
    n = values.shape[0]
    at = np.arange(n)
    ik = red.solve(at, values, np.zeros(n, dtype=np.int64))
    slot = sel.slot
    lad = ik.ladder(limits)
    # Per sample, the candidate of the search's slot nearest the search's joint vector.
    same = lad.valid & (lad.slot == slot[:, None])
    with np.errstate(invalid="ignore"):
        dist = np.abs(lad.q - sel.q[:, None, :]).max(axis=-1)
    dist = np.where(same, dist, np.inf)
    keep = np.isfinite(dist.min(axis=1)) & (dist.min(axis=1) <= o.jump_threshold)
    if not keep.any():
        return None
    mixed = np.where(keep, values, stair)
    if np.any(ValueStep(red.max_change, red.period).change(mixed[:-1], mixed[1:])
              > red.max_change * (1.0 + 1e-9)):  # fmt: skip
        return None
    order = np.concatenate([at[keep], at[~keep]])
    both = PathIK.concatenated([ik.rows(at[keep]), stair_ik.rows(at[~keep])])
    mixed_ik = both.rows(np.argsort(order, kind="stable"))
    try:
        selection = select_branches(mixed_ik, limits, start, o, path)
    except PlanningError:
        return None
    return Resolution(mixed, mixed_ik, selection, refined=True)


def resolve_roll(robot: Robot, path: SampledPath, tolerance: ArrayLike, limits: Limits,
                 start: FloatArray | None, o: PlanOptions, *,
                 grid: RollGrid = RollGrid()) -> tuple[SampledPath, PathIK, Selection]:  # noqa: B008  # fmt: skip
    """The rotation about the tool z axis per sample, chosen with the branch (see module).

    Args:
        robot: The arm.
        path: The sampled path (its roll is replaced).
        tolerance: Per sample, how far the roll may leave the path's orientation, shape (n,)
            [rad], in [0, pi] (pi: free); see :func:`sample_tolerance`.
        limits: The plan's limits.
        start: Anchor configuration, shape (6,) [rad], or None.
        o: The plan's options (IK method, jump threshold, cost, weights).
        grid: The grid of rotations and the refinement.

    Returns:
        The path with its roll (n,) [rad] (continuous; within the tolerance, modulo 2*pi where
        the roll is free), the IK of its targets (``path.targets``) and the branch selection.
        With a tolerance of 0 everywhere: the path, :func:`solve_along_path` and
        :func:`select_branches` exactly as without a roll.

    Raises:
        UnreachableWaypoint: no rotation within the tolerance reaches a sample (naming the
            request waypoint: "no rotation about the tool z axis within +-20 deg reaches the
            pose at waypoint 7").
        Discontinuity: no continuous sequence of rotations and branches.
    """
    tol = np.asarray(tolerance, dtype=np.float64)
    if not np.any(tol > 0.0):
        ik = solve_along_path(robot, path.poses, o.ik_method)
        return path, ik, select_branches(ik, limits, start, o, path)
    red = ToolRoll(robot, path, tol, o.ik_method, grid)
    res = resolve(red, path, limits, start, o, smoothing=grid.smoothing)
    return path.with_roll(res.values), res.ik, res.selection
