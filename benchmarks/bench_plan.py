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
  vs ours (HIIKA + DP) on the same square: time per point and the worst FK error;
- blended corners (issue 11): the square exact and blended with 5 and 10 mm radii, both as
  examples/square.json's 100 waypoints (every waypoint blended: the radius is reduced to half
  of the 8 mm spacing, with warnings) and as its 4 corners (5 waypoints, densified): duration
  and its ratio to the exact one;
- a straight line at 50 mm/s (the square's first side, 0.2 m, ``speed`` 0.05 m/s): the share
  of the motion at cruise speed (within 1 % of 0.05 m/s), the tool speed measured by FK finite
  differences of the output samples, not the planner's numbers;
- smoothness of every example (examples/*.json, planned with its process settings): per joint,
  the share of the accelerations' spectral energy above 5 Hz (accelerations at the output
  sample period, mean removed, ``numpy.fft.rfft``, energy |F|^2), the range over the joints.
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
from planner import parse_request, plan, pose_to_dict
from planner.ladder import expand_candidates
from planner.path import sample_path
from planner.process import Process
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


def plan_request(req, process: Process | None = None):
    """Plan a parsed request with its own process settings, or the ones given."""
    return plan(req.robot, req.waypoints, start=req.start, options=req.options,
                limits=req.limits, process=req.process if process is None else process)  # fmt: skip


def with_radius(m: int, radius: float) -> Process:
    """m waypoints blended with ``radius`` [m] (the first and last stay exact)."""
    return Process(np.full(m, radius), np.full(m, np.inf), np.zeros(m))


def bench_blends(square_doc: dict) -> list[str]:
    """The square exact vs blended with 5 and 10 mm: duration and ratio to exact."""
    corners = dict(square_doc, waypoints=[square_doc["waypoints"][i] for i in (0, 25, 50, 75, 0)],
                   interpolation={"densify": True})  # fmt: skip
    rows = ["blended corners: duration [s] (ratio to exact)"]
    for label, doc in (("square.json, 100 waypoints", square_doc),
                       ("its 4 corners, 5 waypoints", corners)):  # fmt: skip
        req = parse_request(doc)
        m = req.waypoints.shape[0]
        cells, exact = [], None
        for radius in (0.0, 0.005, 0.01):
            traj = plan_request(req, with_radius(m, radius))
            d = traj.diagnostics.duration
            exact = d if exact is None else exact
            warn = len(traj.diagnostics.warnings)
            cells.append(f"{1e3 * radius:4.0f} mm {d:6.3f} ({d / exact:.3f}"
                         f"{f', {warn} warnings' if warn else ''})")  # fmt: skip
        rows.append(f"  {label:<27} " + " | ".join(cells))
    return rows


def tool_speeds(robot, traj) -> tuple[np.ndarray, np.ndarray]:
    """Tool point speed by FK finite differences of the output samples: (speeds, intervals)."""
    p = forward_kinematics(robot, traj.positions)[:, :3, 3]
    dt = np.diff(traj.times)
    return np.linalg.norm(np.diff(p, axis=0), axis=1) / dt, dt


def bench_line(square_doc: dict, speed: float = 0.05) -> list[str]:
    """A straight line at ``speed`` [m/s]: the share of the motion at cruise speed."""
    doc = dict(square_doc, waypoints=[dict(square_doc["waypoints"][i], speed=speed)
                                      for i in (0, 25)],
               interpolation={"densify": True})  # fmt: skip
    req = parse_request(doc)
    t0 = time.perf_counter()
    traj = plan_request(req)
    elapsed = time.perf_counter() - t0
    v, dt = tool_speeds(req.robot, traj)
    cruise = float(np.sum(dt[np.abs(v - speed) <= 0.01 * speed]))
    cruise2 = float(np.sum(dt[np.abs(v - speed) <= 0.02 * speed]))
    length = float(np.linalg.norm(req.waypoints[1, :3, 3] - req.waypoints[0, :3, 3]))
    total = traj.diagnostics.duration
    return [f"straight line at {1e3 * speed:.0f} mm/s ({1e3 * length:.0f} mm, the square's first "
            f"side; FK finite differences of the {traj.times.size} output samples):",
            f"  duration {total:.3f} s (length / speed {length / speed:.3f} s), at cruise speed "
            f"(within 1 %) {cruise:.3f} s = {100 * cruise / total:.1f} % of the total; "
            f"within 2 % {100 * cruise2 / total:.1f} %; peak {1e3 * v.max():.2f} mm/s "
            f"({v.max() / speed:.4f} x); plan {1e3 * elapsed:.0f} ms"]  # fmt: skip


def high_frequency_share(acc: np.ndarray, period: float,
                         above: float = 5.0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Per joint, the share of the accelerations' spectral energy above ``above`` [Hz].

    Args:
        acc: Joint accelerations at the output samples, shape (n, 6) [rad/s^2].
        period: The sample period [s].
        above: The frequency threshold [Hz].

    Returns:
        The shares, shape (6,), in [0, 1], and the RMS of the part above ``above`` (the
        accelerations high-passed by zeroing the lower bins), shape (6,) [rad/s^2].
    """
    F = np.fft.rfft(acc - acc.mean(axis=0), axis=0)
    energy = np.abs(F) ** 2
    high = np.fft.rfftfreq(acc.shape[0], period) > above
    part = np.fft.irfft(np.where(high[:, None], F, 0.0), n=acc.shape[0], axis=0)
    return energy[high].sum(axis=0) / energy.sum(axis=0), np.sqrt(np.mean(part**2, axis=0))


def bench_smoothness() -> list[str]:
    """Every example: the range over the joints of the acceleration energy above 5 Hz."""
    rows = ["smoothness: share of the joint accelerations' spectral energy above 5 Hz, "
            "min - max over the joints (per joint), and the largest RMS of that part"]  # fmt: skip
    for path in sorted((ROOT / "examples").glob("*.json")):
        req = parse_request(json.loads(path.read_text()))
        try:
            traj = plan_request(req)
        except Exception as err:  # noqa: BLE001 (a benchmark reports every failure)
            rows.append(f"  {path.stem:<15} did not plan: {type(err).__name__}: {err}")
            continue
        # The output's last sample is at the exact end, closer than a period: left out.
        period = float(np.median(np.diff(traj.times)))
        share, rms = high_frequency_share(traj.accelerations[:-1], period)
        share *= 100
        rows.append(f"  {path.stem:<15} {share.min():5.1f} - {share.max():5.1f} %   ("
                    + ", ".join(f"{v:.1f}" for v in share) + f"); RMS above 5 Hz <= "
                    f"{rms.max():.3f} rad/s^2")  # fmt: skip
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
    square_doc = json.loads((ROOT / "examples" / "square.json").read_text())
    rows.append("")
    rows += bench_blends(square_doc)
    rows.append("")
    rows += bench_line(square_doc)
    rows.append("")
    rows += bench_smoothness()
    print("\n".join(rows))


if __name__ == "__main__":
    main()
