"""Benchmark of planner.plan: stage times, duration ratio, DP vs greedy, the paper's method.

Run: ``.venv/bin/python benchmarks/bench_plan.py [--repeats N]``. Prints one table with the CPU,
Python and library versions. Asserts nothing about time. Stage times are wall times (the
planner's diagnostics); the total is given in CPU time too, which varies less on a shared
machine.

Rows:
- the paper's 100-point square (examples/square.json) and a 1,000-point path (1,000 waypoints
  on the circle through examples/circle.json's vertices, ``densify: false``): median and p95 of each
  stage and of the whole plan, the duration and its ratio to the TOPP-RA-only duration;
- DP vs greedy branch selection on the square's IK ladder: path cost and jumps;
- the paper's method (``method="paper"`` IK, greedy minimum joint change from the previous point)
  vs ours (HIIKA + DP) on the same square: time per point and the worst FK error.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np
from machine import cpu_name  # noqa: E402

import hiika
from hiika import forward_kinematics, pose_errors
from planner import parse_request, plan
from planner.ladder import expand_candidates
from planner.path import sample_path
from planner.selection import SelectionError, select_dp, select_greedy

ROOT = Path(__file__).resolve().parents[1]




def stats(xs: list[float]) -> str:
    """Median / p95 in ms."""
    a = 1e3 * np.asarray(xs)
    return f"{np.median(a):8.2f} / {np.percentile(a, 95):8.2f}"


def bench_plan(name: str, req, repeats: int) -> list[str]:
    """Stage times and totals of repeated plans."""
    plan(req.robot, req.waypoints, start=req.start, options=req.options)  # warm up
    totals, cpu, stages = [], [], {}
    traj = None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        traj = plan(req.robot, req.waypoints, start=req.start, options=req.options)
        totals.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        for k, v in traj.diagnostics.stage_times.items():
            stages.setdefault(k, []).append(v)
    d = traj.diagnostics
    rows = [f"{name}: {req.waypoints.shape[0]} waypoints, {d.path_samples} IK samples, "
            f"{repeats} runs; median / p95 [ms]"]  # fmt: skip
    rows += [f"  {k:<10} {stats(v)}" for k, v in stages.items()]
    rows.append(f"  {'total':<10} {stats(totals)}   (per waypoint "
                f"{1e6 * np.median(totals) / req.waypoints.shape[0]:.0f} us)")  # fmt: skip
    rows.append(f"  {'total CPU':<10} {stats(cpu)}   (time.process_time; the stages are wall)")
    rows.append(
        f"  duration {d.duration:.3f} s, TOPP-RA only {d.time_optimal_duration:.3f} s, "
        f"ratio {d.duration_ratio:.3f}; deviation {1e3 * d.max_deviation_position:.3f} mm"
    )
    return rows


def ladder_of(req, method: str = "hiika"):
    """The IK ladder of the request's path samples and the IK time [s]."""
    path = sample_path(req.waypoints, densify=req.options.densify)
    t0 = time.perf_counter()
    r = hiika.solve_ik(req.robot, path.poses, method=method)
    dt = time.perf_counter() - t0
    lad = expand_candidates(r.q, r.exists, r.within_limits, req.robot.q_min, req.robot.q_max,
                            singular=r.singular)  # fmt: skip
    return path, lad, dt


def bench_selection(req) -> list[str]:
    """DP vs greedy on the square's ladder (time-like cost, same threshold)."""
    _, lad, _ = ladder_of(req)
    v = req.robot.v_max
    rows = ["branch selection on the square (cost = sum max_j |dq_j| / v_max_j):"]
    for start_name, start in (("no start", None), ("start = home", req.robot.home)):
        t0 = time.perf_counter()
        dp = select_dp(lad, v, start=start)
        t_dp = time.perf_counter() - t0
        t0 = time.perf_counter()
        gr = select_greedy(lad, v, start=start)
        t_gr = time.perf_counter() - t0
        rows.append(f"  {start_name:<13} DP cost {dp.cost:.4f} jumps {dp.jumps} "
                    f"max step {dp.max_step.max():.3f} rad ({1e3 * t_dp:.2f} ms) | greedy cost "
                    f"{gr.cost:.4f} jumps {gr.jumps} max step {gr.max_step.max():.3f} rad "
                    f"({1e3 * t_gr:.2f} ms)")  # fmt: skip
    return rows


def bench_paper(req, repeats: int) -> list[str]:
    """The paper's method (its IK, greedy minimum joint change) vs HIIKA + DP."""
    rows = ["the paper's method vs ours on the square (IK + selection):"]
    for label, method, selector in (("paper + greedy", "paper", select_greedy),
                                    ("hiika + DP", "hiika", select_dp)):  # fmt: skip
        times, result = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            path, lad, _ = ladder_of(req, method)
            try:
                kw = {"cost": "l2"} if selector is select_greedy else {}
                result = selector(lad, req.robot.v_max, **kw)
            except SelectionError as err:
                result = err
            times.append(time.perf_counter() - t0)
        per_point = 1e6 * np.median(times) / len(path)
        if isinstance(result, SelectionError):
            rows.append(f"  {label:<15} {per_point:7.1f} us/point, failed: {result}")
            continue
        dp, dr = pose_errors(forward_kinematics(req.robot, result.q), path.poses)
        rows.append(f"  {label:<15} {per_point:7.1f} us/point, worst FK error {dp.max():.2e} m "
                    f"{dr.max():.2e} rad, jumps {result.jumps}, max step "
                    f"{result.max_step.max():.3f} rad")  # fmt: skip
    return rows


def main() -> None:
    """Run every benchmark and print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=21)
    args = ap.parse_args()
    square = parse_request(json.loads((ROOT / "examples" / "square.json").read_text()))
    circle = parse_request(json.loads((ROOT / "examples" / "circle.json").read_text()))
    # 1,000 waypoints on the true circle through circle.json's 73 vertices (a 72-gon: sampled
    # densely, its vertices would be sharp corners every 14 waypoints), taken as given.
    P = circle.waypoints[:, :3, 3]
    centre = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - centre)
    e1, e2 = vt[0], vt[1]
    radius = float(np.mean(np.linalg.norm(P - centre, axis=1)))
    angles = np.linspace(0.0, 2.0 * np.pi, 1000)
    start = np.arctan2((P[0] - centre) @ e2, (P[0] - centre) @ e1)
    dense = np.repeat(circle.waypoints[:1], angles.size, axis=0)
    dense[:, :3, 3] = centre + radius * (
        np.cos(start + angles)[:, None] * e1 + np.sin(start + angles)[:, None] * e2
    )
    big = json.loads((ROOT / "examples" / "circle.json").read_text())
    from planner import pose_to_dict

    big["waypoints"] = [pose_to_dict(T) for T in dense]
    big["interpolation"] = {"densify": False}
    big = parse_request(big)

    libs = ", ".join(f"{p} {version(p)}" for p in ("numpy", "scipy", "toppra", "ruckig"))
    rows = [
        f"CPU: {cpu_name()} ({len(__import__('os').sched_getaffinity(0))} cores available)",
        f"Python {sys.version.split()[0]}, {libs}",
        "",
    ]
    rows += bench_plan("square (examples/square.json)", square, args.repeats)
    rows.append("")
    rows += bench_plan("1,000-point circle", big, max(3, args.repeats // 4))
    rows.append("")
    rows += bench_selection(square)
    rows.append("")
    rows += bench_paper(square, max(3, args.repeats // 4))
    print("\n".join(rows))


if __name__ == "__main__":
    main()
