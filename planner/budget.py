"""The cost of a plan, bounded before the work that would spend it.

A request of a few kilobytes can ask for unbounded work: a step of a picometre, a velocity
scale of 1e-9. Each quantity that sizes an allocation of :func:`planner.plan` is bounded
before that allocation, from what is known at that point, and a request beyond the bound is
refused with :class:`BudgetExceeded` (an :class:`planner.InvalidRequest`: a 422), naming the
request field that drives it and the value that would fit:

- **Path samples** (IK, selection, precision), before sampling, from the request alone
  (:func:`path_sample_bound`: the waypoints' distances and rotations over the steps, plus
  the blend curves' samples from their radii), and again before each bisection round inserts
  samples (:func:`admit_bisection`).
- **Check-grid points** of the jerk stage (1 kHz in the smoothed law's time, the most memory
  of a long plan), right after TOPP-RA: its time-optimal duration plus the smoothing window
  is the smoothed law's duration exactly, known before the grid is allocated
  (:func:`admit_timing`). No bound on the duration is available before IK: the joint-space
  path's length is not known until the branches are chosen.
- **Output samples**, once the time law's duration is known and before the samples are
  evaluated (:func:`admit_output`), for the timed path and for an approach move.

The memory a quantity costs is measured (the peak RSS of plans of growing size, see
:data:`BYTES_PER_PATH_SAMPLE`, :data:`BYTES_PER_CHECK_POINT`); :meth:`Budget.of_memory` turns a
memory allowance per worker into the counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hiika import pose_errors

from .types import FloatArray, InvalidRequest, Limits, Loc, PlanOptions

#: Peak memory per path sample [bytes]: IK results (8 slots), the ladder of candidates and the
#: DP's back pointers, the precision check. Measured: 36,000 samples of the square's first 10
#: waypoints (max_step_translation 2e-6 m) peak 70 MB above the idle worker (1.9 kB each),
#: rounded up for the free roll's several IK batches.
BYTES_PER_PATH_SAMPLE = 4_000

#: Peak memory per point of the jerk stage's check grid [bytes]: its per-joint arrays, sparse
#: basis and each pass's temporaries, and the output samples of the same duration. Measured:
#: plans of 65 s and 195 s (velocity_scale 3e-3, 1e-3) peak 275 MB and 810 MB above the idle
#: worker, 4.2 kB per check point at 1 kHz.
BYTES_PER_CHECK_POINT = 4_500

#: Spacing of the jerk stage's check grid [s] (:func:`planner.time_law.jerk_limited_law`).
CHECK_PERIOD = 1e-3

#: Default memory one plan may use beyond the idle worker [bytes]: with the idle worker's
#: 230 MB, two workers and the server fit the compose file's 1 GiB per replica.
DEFAULT_WORK_BYTES = 256 * 2**20

#: Default most samples of a response (the service's ``max_samples``).
DEFAULT_MAX_SAMPLES = 100_000


@dataclass(frozen=True)
class Budget:
    """How much work one plan may do.

    Attributes:
        max_path_samples: Most Cartesian path samples (sampling, and after bisection).
        max_check_points: Most points of the jerk stage's check grid.
        max_output_samples: Most samples of the trajectory returned.
    """

    max_path_samples: int
    max_check_points: int
    max_output_samples: int = DEFAULT_MAX_SAMPLES

    @classmethod
    def of_memory(cls, work_bytes: int = DEFAULT_WORK_BYTES,
                  max_output_samples: int = DEFAULT_MAX_SAMPLES) -> Budget:  # fmt: skip
        """The counts that fit ``work_bytes`` [bytes] of memory (each on its own: the path
        samples' memory is freed stage by stage only in part, so each gets the whole)."""
        return cls(max_path_samples=max(2, work_bytes // BYTES_PER_PATH_SAMPLE),
                   max_check_points=max(2, work_bytes // BYTES_PER_CHECK_POINT),
                   max_output_samples=max_output_samples)  # fmt: skip


DEFAULT_BUDGET = Budget.of_memory()


def budget_of(o: PlanOptions) -> Budget:
    """The budget of a plan's options: ``max_samples`` (output samples) and ``work_bytes``
    (memory beyond the idle process [bytes])."""
    return Budget.of_memory(int(o.work_bytes), int(o.max_samples))


class BudgetExceeded(InvalidRequest):
    """A request whose work would exceed the budget, refused before that work.

    Attributes:
        quantity: What would be too large: "path_samples", "check_points", "output_samples".
        needed: How many the request asks for (a lower bound where not yet known exactly).
        allowed: How many the budget allows.
    """

    def __init__(self, loc: Loc, quantity: str, needed: int, allowed: int, advice: str) -> None:
        self.quantity, self.needed, self.allowed, self.advice = quantity, needed, allowed, advice
        what = quantity.replace("_", " ")
        message = f"the request needs {needed:,} {what}, more than the {allowed:,} a plan may use"
        super().__init__(loc, f"{message}: {advice}" if advice else message)
        # The service's type of the refusal (its "too many samples" after the work, before).
        self.reason = "too_many_samples"
        self.errors = ((self.loc, self.reason, str(self)),)


# ---------------------------------------------------------------------------- before sampling
def path_sample_bound(waypoints: FloatArray, o: PlanOptions,
                      blend_radius: FloatArray | None = None) -> tuple[int, int, int]:  # fmt: skip
    """An upper bound on the samples :func:`planner.path.sample_path` makes, and its parts.

    O(m) work and memory: no sample is made.

    Args:
        waypoints: The checked waypoints, shape (m, 4, 4) [m].
        o: The steps and ``densify``.
        blend_radius: The blend radius of each waypoint, shape (m,) [m], or None.

    Returns:
        ``(bound, by_translation, by_rotation)``: the bound, and the samples the straight
        segments' distances and rotations alone ask for (which one drives the bound).
    """
    m = waypoints.shape[0]
    if m < 2:
        return m, 0, 0
    dp, dr = pose_errors(waypoints[:-1], waypoints[1:])
    if not o.densify:
        bound, by_t, by_r = m, 0, 0
    else:
        with np.errstate(over="ignore"):
            nt = np.ceil(dp / o.max_step_translation)
            nr = np.ceil(dr / o.max_step_rotation)
        by_t, by_r = _int(np.sum(nt)), _int(np.sum(nr))
        bound = _int(np.sum(np.maximum(1.0, np.maximum(nt, nr)))) + 1
    if blend_radius is not None and m > 2:
        r = np.minimum(np.asarray(blend_radius, dtype=np.float64)[1:-1],
                       0.5 * np.minimum(dp[:-1], dp[1:]))  # fmt: skip
        from .blend import BLEND_CHORD_TOLERANCE

        with np.errstate(over="ignore", invalid="ignore"):
            # planner.blend.sample_parameters: max(2.5 r / step, sqrt(7.5 r / (8 tol))) steps,
            # even, refined to the rotation step; the rotation of a curve is at most the two
            # neighbouring segments', at most 1.875x its mean rate (the quintic smoothstep).
            n = np.maximum(2.5 * r / o.max_step_translation,
                           np.sqrt(7.5 * r / (8.0 * BLEND_CHORD_TOLERANCE)))
            rot = 1.05 * 1.875 * 2.0 * (dr[:-1] + dr[1:]) / o.max_step_rotation
            curve = np.where(r > 0.0, np.maximum(n, rot) + 4.0, 0.0)
        bound += _int(np.sum(curve))
    return bound, by_t, by_r


def _int(x: float) -> int:
    """A count as an int, saturating (an overflowing float sum stays a refusal)."""
    return int(x) if math.isfinite(x) and x < 2**62 else 2**62


def admit_path(waypoints: FloatArray, o: PlanOptions, blend_radius: FloatArray | None,
               budget: Budget) -> int:  # fmt: skip
    """The bound of :func:`path_sample_bound`, when within the budget.

    Raises:
        BudgetExceeded: at ``("interpolation", "max_step_translation")`` or
            ``("interpolation", "max_step_rotation")`` (whichever asks for more samples), or
            ``("waypoints",)`` when the waypoints themselves (or their blends) are too many.
    """
    bound, by_t, by_r = path_sample_bound(waypoints, o, blend_radius)
    allowed = budget.max_path_samples
    if bound <= allowed:
        return bound
    m = waypoints.shape[0]
    room = max(1, allowed - m - 1)
    if o.densify and max(by_t, by_r) > allowed - m:
        name, step = (("max_step_translation", o.max_step_translation) if by_t >= by_r else
                      ("max_step_rotation", o.max_step_rotation))  # fmt: skip
        unit = "m" if name == "max_step_translation" else "rad"
        # The steps scale the samples as 1/step: this step makes the segments fit the room.
        fits = step * max(by_t, by_r) / room
        raise BudgetExceeded(("interpolation", name), "path_samples", bound, allowed,
                             f"interpolation.{name} >= {fits:.3g} {unit} would fit")  # fmt: skip
    raise BudgetExceeded(("waypoints",), "path_samples", bound, allowed,
                         "send fewer waypoints or smaller blend radii")  # fmt: skip


def admit_bisection(n_samples: int, inserted: int, o: PlanOptions, budget: Budget) -> None:
    """Before a bisection round inserts ``inserted`` samples into ``n_samples``.

    Raises:
        BudgetExceeded: at ``("interpolation", "precision")``.
    """
    needed = n_samples + inserted
    if needed > budget.max_path_samples:
        raise BudgetExceeded(("interpolation", "precision"), "path_samples", needed,
                             budget.max_path_samples,
                             f"the precision check of {o.precision:g} m / "
                             f"{o.precision_rotation:g} rad bisects too often; a larger "
                             "interpolation.precision or a coarser path would fit")  # fmt: skip


# ------------------------------------------------------------------------------- after TOPP-RA
#: Where a duration beyond the budget is placed until the plan names the field that drives it
#: (:func:`duration_loc`).
DURATION_LOC: Loc = ("limits",)


def admit_timing(time_optimal: float, tau: float, knots: int, sample_period: float,
                 budget: Budget) -> None:  # fmt: skip
    """After TOPP-RA, before the jerk stage allocates its check grid.

    The smoothed law lasts exactly ``time_optimal + tau`` (the box filter adds its window),
    the check grid has a point every :data:`CHECK_PERIOD` of it and two at each of its kinks
    and knots; the output lasts at least as long (the warp only slows down).

    Args:
        time_optimal: TOPP-RA's duration [s].
        tau: The smoothing window a_max / j_max [s].
        knots: Kinks and knots checked on both sides (2 per TOPP-RA gridpoint, 1 per knot).
        sample_period: Output sample period [s].
        budget: The budget.

    Raises:
        BudgetExceeded: at :data:`DURATION_LOC`, quantity "check_points" or
            "output_samples".
    """
    duration = time_optimal + tau
    admit_output(duration, sample_period, budget)
    check = _int(duration / CHECK_PERIOD) + 2 + 2 * knots
    if not check <= budget.max_check_points:
        longest = budget.max_check_points * CHECK_PERIOD
        raise BudgetExceeded(DURATION_LOC, "check_points", check, budget.max_check_points,
                             f"the time-optimal duration is {duration:.4g} s, and a plan may "
                             f"last about {longest:.4g} s")  # fmt: skip


def admit_output(duration: float, sample_period: float, budget: Budget) -> None:
    """Before the output samples of a motion of ``duration`` [s] are evaluated.

    Raises:
        BudgetExceeded: at :data:`DURATION_LOC`, quantity "output_samples".
    """
    n = _int(duration / sample_period) + 2
    if not n <= budget.max_output_samples:
        fits = duration / max(1, budget.max_output_samples - 2)
        raise BudgetExceeded(DURATION_LOC, "output_samples", n, budget.max_output_samples,
                             f"the trajectory lasts {duration:.4g} s; sample_period >= "
                             f"{fits:.3g} s would fit, or a faster or shorter path")  # fmt: skip


def duration_loc(o: PlanOptions, robot_limits: Limits, given: Limits | None,
                 tool_limited: bool, err: BudgetExceeded) -> tuple[Loc, str]:  # fmt: skip
    """The request field that drives a duration beyond the budget, and what would fit.

    The sample period for output samples when it is finer than the default; else a scale
    factor below 1 (the smaller); else the tool limits; else the limit override farthest from
    the robot's (as a ratio: a small velocity or acceleration lengthens the law, a large
    acceleration or a small jerk its smoothing window a / j); else the sample period (output
    samples) or the waypoints (the path is that long).

    Args:
        o: The options (scale factors).
        robot_limits: The robot's own limits.
        given: The request's overrides (unscaled), or None.
        tool_limited: Whether the request limits the tool's motion.
        err: The refusal.
    """
    ratio = err.needed / max(1, err.allowed)
    if err.quantity == "output_samples" and o.sample_period < PlanOptions.sample_period:
        return ("sample_period",), err.advice
    scales = {"velocity_scale": o.velocity_scale, "acceleration_scale": o.acceleration_scale}
    name = min(scales, key=lambda k: scales[k])
    if scales[name] < 1.0:
        # The duration falls as 1/velocity_scale where the velocity binds (as
        # 1/sqrt(acceleration_scale) where the acceleration does): a lower bound of what fits.
        power = 1.0 if name == "velocity_scale" else 2.0
        fits = min(1.0, scales[name] * ratio**power)
        return ("limits", name), f"limits.{name} >= {fits:.3g} would fit; {err.advice}"
    if tool_limited:
        return ("tool_limits",), err.advice
    if given is not None:
        spread = {}
        for key, attr in (("velocity", "v_max"), ("acceleration", "a_max"), ("jerk", "j_max")):
            r = np.asarray(getattr(given, attr), dtype=np.float64) / np.asarray(
                getattr(robot_limits, attr), dtype=np.float64)  # fmt: skip
            with np.errstate(divide="ignore"):
                spread[key] = float(np.max(np.abs(np.log(r))))
        key = max(spread, key=lambda k: spread[k])
        return ("limits", key), err.advice
    if err.quantity == "output_samples":
        return ("sample_period",), err.advice
    return ("waypoints",), f"a shorter path; {err.advice}"


def relocated(err: BudgetExceeded, where: tuple[Loc, str]) -> BudgetExceeded:
    """The same refusal at ``where``'s location, with its advice."""
    loc, advice = where
    return BudgetExceeded(loc, err.quantity, err.needed, err.allowed, advice)
