"""IK benchmark: HIIKA, the closed form and the paper's Algorithm 1 against EAIK, in one run.

Usage: python benchmarks/bench_ik.py [--n 10000] [--single 1000] [--paper 100] [--repeat 5]

Poses are the FK of seeded random joint vectors inside the paper arm's limits. For each method:
time per pose as median and p95 (single-pose calls: over poses; batch: wall / n over repeated
runs), solutions per pose, the largest FK errors, and how often the configuration that made the
pose is among the solutions. Times are also given as a ratio to EAIK's single-pose median time,
measured in the same run. A second table gives CPU time (time.process_time, robust on a shared
machine): per pose for the batch and the single-pose loop, and per call for calls of 100 poses
(the planner's typical call). Nothing here asserts anything about time.

The kernels are compiled for the CPU numba is told of: the host's by default, or the one named by
NUMBA_CPU_NAME (and NUMBA_CPU_FEATURES), which the header prints. The image compiles them for
``generic`` so that its cache holds on any x86-64 machine; to measure what that costs, run this
once per value, each with a fresh NUMBA_CACHE_DIR, e.g.
``NUMBA_CPU_NAME=generic NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/bench_ik.py``.
"""

from __future__ import annotations

import argparse
import platform
import time
from importlib.metadata import version

import numba
import numpy as np
from llvmlite import binding as llvm
from machine import cpu_name  # noqa: E402

import hiika
from hiika import link_frames


def wrapped(d: np.ndarray) -> np.ndarray:
    return (d + np.pi) % (2 * np.pi) - np.pi


def stats(q: np.ndarray, T: np.ndarray, sols: list[np.ndarray], robot: hiika.Robot) -> dict:
    """Solutions per pose, max errors (by our FK) and recovery rate for lists of (k, 6)."""
    counts = np.array([s.shape[0] for s in sols])
    allq = np.concatenate([s for s in sols if s.size] or [np.zeros((0, 6))])
    owner = np.repeat(np.arange(len(sols)), counts)
    if allq.shape[0]:
        dp, dr = hiika.pose_errors(hiika.forward_kinematics(robot, allq), T[owner])
        pe, oe = float(dp.max()), float(dr.max())
    else:
        pe = oe = float("nan")
    rec = 0
    for i, s in enumerate(sols):
        if s.size and np.min(np.max(np.abs(wrapped(s - q[i])), axis=1)) < 1e-6:
            rec += 1
    return {"sol": counts.mean(), "pos": pe, "ori": oe, "rec": rec / len(sols)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=10_000, help="poses")
    ap.add_argument("--single", type=int, default=1_000, help="poses for our single-pose calls")
    ap.add_argument("--paper", type=int, default=100, help="poses for Algorithm 1 (slow)")
    ap.add_argument("--repeat", type=int, default=5, help="repetitions of each batch run")
    args = ap.parse_args()

    from eaik.IK_Homogeneous import HomogeneousRobot

    robot = hiika.load_robot("paper-arm")
    hiika.warm_up(robot)  # compiled kernels loaded (or compiled) before anything is timed
    rng = np.random.default_rng(2026)
    q = rng.uniform(robot.q_min, robot.q_max, size=(args.n, 6))
    T = hiika.forward_kinematics(robot, q)
    F = link_frames(robot, np.zeros((1, 6)))[0]
    bot = HomogeneousRobot(np.concatenate([F, (F[5] @ robot.T_6_tool)[None]]))

    rows = []
    cpu_rows = []

    def cpu_per(fn, count: int, repeat: int) -> float:
        """Smallest CPU time of ``repeat`` runs of fn, divided by count [s]."""
        best = float("inf")
        for _ in range(repeat):
            t0 = time.process_time()
            fn()
            best = min(best, time.process_time() - t0)
        return best / count

    # EAIK, single-pose loop over all poses, then its batched call.
    times, sols = [], []
    for i in range(args.n):
        t0 = time.perf_counter()
        s = bot.IK(T[i])
        times.append(time.perf_counter() - t0)
        Q = np.asarray(s.Q)
        sols.append(Q[~np.asarray(s.is_LS, dtype=bool)] if Q.size else np.zeros((0, 6)))
    eaik_med = float(np.median(times))
    rows.append(("EAIK", "single", np.median(times), np.percentile(times, 95),
                 stats(q, T, sols, robot)))
    per = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        bot.IK_batched(list(T))
        per.append((time.perf_counter() - t0) / args.n)
    rows.append(("EAIK", "batch", np.median(per), np.percentile(per, 95), rows[0][4]))
    eaik_cpu = cpu_per(lambda: [bot.IK(T[i]) for i in range(args.n)], args.n, 3)
    cpu_rows.append(("EAIK", eaik_cpu, eaik_cpu, cpu_per(lambda: bot.IK_batched(list(T)), args.n,
                                                         args.repeat), float("nan")))

    for method in ("hiika", "analytic"):
        m = min(args.single, args.n)
        times, sols = [], []
        for i in range(m):
            t0 = time.perf_counter()
            r = hiika.solve_ik(robot, T[i], method=method)
            times.append(time.perf_counter() - t0)
            sols.append(r.solutions())
        rows.append((method, f"single ({m})", np.median(times), np.percentile(times, 95),
                     stats(q[:m], T[:m], sols, robot)))
        per = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = hiika.solve_ik(robot, T, method=method)
            per.append((time.perf_counter() - t0) / args.n)
        sols = [res.solutions(i) for i in range(args.n)]
        rows.append((method, "batch", np.median(per), np.percentile(per, 95),
                     stats(q, T, sols, robot)))
        m100 = min(100, args.n)
        cpu_rows.append((
            method,
            cpu_per(lambda me=method, m=m: [hiika.solve_ik(robot, T[i], method=me)
                                             for i in range(m)], m, 3),
            cpu_per(lambda me=method: hiika.solve_ik(robot, T, method=me), args.n, args.repeat),
            float("nan"),
            cpu_per(lambda me=method, k=m100: [hiika.solve_ik(robot, T[j : j + k], method=me)
                                               for j in range(0, 10 * k, k)], 10, 3),
        ))

    m = min(args.paper, args.n)
    times, sols = [], []
    for i in range(m):
        t0 = time.perf_counter()
        r = hiika.solve_ik(robot, T[i], method="paper")
        times.append(time.perf_counter() - t0)
        sols.append(r.solutions())
    rows.append(("paper", f"single ({m})", np.median(times), np.percentile(times, 95),
                 stats(q[:m], T[:m], sols, robot)))
    t0 = time.perf_counter()
    res = hiika.solve_ik(robot, T[:m], method="paper")
    wall = (time.perf_counter() - t0) / m
    sols = [res.solutions(i) for i in range(m)]
    rows.append(("paper", f"batch ({m})", wall, wall, stats(q[:m], T[:m], sols, robot)))

    print(f"# IK benchmark, {args.n} random poses of paper-arm (seed 2026)")
    print(f"# {cpu_name()}, {platform.machine()}, Python {platform.python_version()}, "
          f"numpy {np.__version__}, eaik {version('eaik')}")
    features = numba.config.CPU_FEATURES
    print(f"# numba {numba.__version__}, compiled for CPU "
          f"{numba.config.CPU_NAME or 'host (' + llvm.get_host_cpu_name() + ')'}, features "
          f"{'host' if features is None else repr(features)}")
    print("| method | calls | median us/pose | p95 us/pose | x EAIK single | solutions/pose "
          "| max pos err [m] | max ori err [rad] | recovered |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, calls, med, p95, st in rows:
        print(f"| {name} | {calls} | {med * 1e6:.1f} | {p95 * 1e6:.1f} | {med / eaik_med:.2f} "
              f"| {st['sol']:.2f} | {st['pos']:.1e} | {st['ori']:.1e} | {100 * st['rec']:.1f} % |")
    eaik_single_cpu = cpu_rows[0][1]
    print()
    print("CPU time (time.process_time, best of repeated runs):")
    print("| method | single call [us] | batch [us/pose] | x EAIK single | EAIK batched [us/pose] "
          "| call of 100 poses [ms] |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, single, batch, _, c100 in cpu_rows:
        eb = f"{cpu_rows[0][3] * 1e6:.1f}" if name == "EAIK" else ""
        c = "" if np.isnan(c100) else f"{c100 * 1e3:.2f}"
        print(f"| {name} | {single * 1e6:.1f} | {batch * 1e6:.1f} "
              f"| {batch / eaik_single_cpu:.2f} | {eb} | {c} |")


if __name__ == "__main__":
    main()
