"""Benchmark of the time-parameterisation stage (planner.timing.time_parameterize).

Run: ``.venv/bin/python benchmarks/bench_timing.py [--paths 5] [--repeats 5]``.

For smooth random 6-DOF joint paths of 100 and 1000 points (the test limits), prints the
median and p95 wall time of the whole stage and of each sub-stage, the duration ratio
(duration / TOPP-RA's velocity/acceleration-only optimum of the same path, the peer measured
in the same run), and the peak utilisation of each limit checked at 1 kHz. Asserts nothing.
"""

from __future__ import annotations

import argparse
import platform
import time
from importlib.metadata import version

import numpy as np
from machine import cpu_name  # noqa: E402

from planner.timing import time_parameterize
from planner.types import Limits

LIMITS = Limits(
    q_min=np.full(6, -10.0), q_max=np.full(6, 10.0),
    v_max=np.array([2.0, 2.0, 2.5, 3.0, 3.0, 3.5]),
    a_max=np.array([5.0, 5.0, 6.0, 8.0, 8.0, 10.0]),
    j_max=np.array([25.0, 25.0, 30.0, 40.0, 40.0, 50.0]),
)


def smooth_path(n: int, seed: int) -> np.ndarray:
    """Returns a smooth random joint path, shape (n, 6) [rad] (as in tests/planner)."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, n)[:, None]
    q = np.zeros((n, 6))
    for k in range(3):
        a = rng.normal(0.0, 1.0 / (k + 1), 6)
        f = rng.uniform(0.3, 1.5) * (k + 1)
        phase = rng.uniform(0.0, 2.0 * np.pi, 6)
        q += a * np.sin(2.0 * np.pi * f * u + phase)
    return q




def polygon_path(corners: int, per_leg: int) -> np.ndarray:
    """Returns a joint-space polygon, shape (corners * per_leg + 1, 6) [rad]: ``corners``
    vertices on a closed curve, each leg sampled at ``per_leg`` equal steps (like IK samples
    of a densely sampled Cartesian polygon, every sample a waypoint)."""
    u = np.linspace(0.0, 2.0 * np.pi, corners + 1)
    vertices = 0.5 * np.stack([np.cos(u + k) * (1 + 0.2 * k) for k in range(6)], axis=1)
    legs = [np.linspace(a, b, per_leg, endpoint=False)
            for a, b in zip(vertices[:-1], vertices[1:], strict=True)]
    return np.vstack([*legs, vertices[-1:]])


def bench_corners() -> None:
    """Duration ratio of one 72-corner polygon at growing sample density.

    Every sample is passed exactly, so the corners get sharper as the samples get denser
    (the interpolating quintic turns within one sample spacing and rings into the legs).
    """
    print("72-corner joint-space polygon, every sample a waypoint:")
    for per_leg in (1, 2, 4, 14):
        qs = polygon_path(72, per_leg)
        tp = time_parameterize(qs, LIMITS)
        print(f"  {per_leg:>2} samples per leg ({qs.shape[0]:>4} waypoints): duration "
              f"{tp.duration:7.3f} s, TOPP-RA {tp.time_optimal_duration:6.3f} s, ratio "
              f"{tp.duration / tp.time_optimal_duration:.3f}")


def main() -> None:
    """Runs the benchmark and prints the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paths", type=int, default=5, help="random paths per size")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per path")
    args = parser.parse_args()
    print(f"CPU: {cpu_name()}; Python {platform.python_version()}; numpy {np.__version__}; "
          f"scipy {version('scipy')}; toppra {version('toppra')}; ruckig {version('ruckig')}")
    time_parameterize(smooth_path(100, 0), LIMITS)  # warm-up: imports, caches
    header = (f"{'points':>6} {'stage':>8} {'median ms':>10} {'p95 ms':>8}   "
              f"{'ratio med':>9} {'ratio max':>9} {'v util':>7} {'a util':>7} {'j util':>7}")
    print(header)
    print("-" * len(header))
    for n in (100, 1000):
        walls: dict[str, list[float]] = {"total": [], "toppra": [], "jerk": [], "output": []}
        ratios, util = [], np.zeros(3)
        for seed in range(args.paths):
            qs = smooth_path(n, seed)
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                tp = time_parameterize(qs, LIMITS)
                walls["total"].append(time.perf_counter() - t0)
                for key in ("toppra", "jerk", "output"):
                    walls[key].append(tp.stage_times[key])
            ratios.append(tp.duration / tp.time_optimal_duration)
            _, qd, qdd, qddd = tp.evaluate(np.arange(0.0, tp.duration, 1e-3))
            util = np.maximum(util, [np.max(np.abs(qd) / LIMITS.v_max),
                                     np.max(np.abs(qdd) / LIMITS.a_max),
                                     np.max(np.abs(qddd) / LIMITS.j_max)])
        for i, (stage, values) in enumerate(walls.items()):
            ms = 1e3 * np.asarray(values)
            tail = (f"   {np.median(ratios):9.3f} {np.max(ratios):9.3f} {util[0]:7.4f} "
                    f"{util[1]:7.4f} {util[2]:7.4f}") if i == 0 else ""
            print(f"{n:>6} {stage:>8} {np.median(ms):10.1f} {np.percentile(ms, 95):8.1f}{tail}")
    print("ratio = duration / TOPP-RA velocity/acceleration-only duration; "
          "util = peak |value| / limit at 1 kHz; 'jerk' = the jerk-limited time law.")
    print()
    bench_corners()


if __name__ == "__main__":
    main()
