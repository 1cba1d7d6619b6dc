"""Benchmark of the free rotation about the tool axis on random straight lines (issue 11).

Run: ``.venv/bin/python benchmarks/bench_process.py [--lines 60] [--seed 0] [--fixed-lines 20]
[--repeats 3]``. Prints the tables with the CPU, Python and library versions. Asserts nothing
about time.

A seeded set of straight lines of the paper arm: a random configuration in the inner 90 % of
the joint ranges gives a reachable tool point; the line runs through it (its midpoint) in a
uniformly random direction, 10-30 cm long, densified. Two sets of tool orientations:

- random: a uniformly random orientation, constant along the line (the issue's lines with
  random tool directions: with the roll fixed, this arm holds few of them);
- reachable: the configuration's own tool orientation (the midpoint is reachable as given).

Each line is planned twice: with the orientation fixed (``process=None``, today's plan) and
with the rotation about the tool's z axis free (``Process.roll_tolerance = pi``). The table
gives the fraction planned, the median and p95 planning time (wall) of the plans that
succeeded, and the median ratio free/fixed of the planning times on the lines both plan.

Few lines plan with the orientation fixed, so a second table compares the two on lines that
do: reachable-set lines drawn (seed + 1) until ``--fixed-lines`` of them plan with the
orientation fixed, each then planned both ways ``--repeats`` times (median per line); the ratio
free/fixed per line, its median and p95, and the share the free rotation plans too.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from machine import cpu_name, versions  # noqa: E402
from scipy.spatial.transform import Rotation

import hiika
from planner import PlanningError, plan
from planner.process import Process

ROBOT = "paper-arm"


def lines(robot: hiika.Robot, count: int, seed: int) -> list[dict]:
    """The seeded lines: ``{"random": (2, 4, 4), "reachable": (2, 4, 4), "length": m}``."""
    rng = np.random.default_rng(seed)
    span = robot.q_max - robot.q_min
    out = []
    for _ in range(count):
        q = rng.uniform(robot.q_min + 0.05 * span, robot.q_max - 0.05 * span)
        T = hiika.forward_kinematics(robot, q)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        length = float(rng.uniform(0.1, 0.3))
        R = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        line = {"length": length}
        for name, rot in (("random", R), ("reachable", T[:3, :3])):
            W = np.tile(np.eye(4), (2, 1, 1))
            W[:, :3, :3] = rot
            W[0, :3, 3] = T[:3, 3] - 0.5 * length * d
            W[1, :3, 3] = T[:3, 3] + 0.5 * length * d
            line[name] = W
        out.append(line)
    return out


def attempt(robot: hiika.Robot, W: np.ndarray, process: Process | None) -> tuple[bool, float, str]:
    """Plan once: (planned, wall time [s], the error's class name or "")."""
    t0 = time.perf_counter()
    try:
        plan(robot, W, process=process)
    except PlanningError as err:
        return False, time.perf_counter() - t0, type(err).__name__
    return True, time.perf_counter() - t0, ""


def ms(xs: list[float]) -> str:
    """Median / p95 in ms, or a dash."""
    if not xs:
        return f"{'-':>8} / {'-':>8}"
    a = 1e3 * np.asarray(xs)
    return f"{np.median(a):8.1f} / {np.percentile(a, 95):8.1f}"


def main() -> None:
    """Plan every line both ways and print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--lines", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fixed-lines", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    robot = hiika.load_robot(ROBOT)
    free = Process(np.zeros(2), np.full(2, np.inf), np.full(2, np.pi))
    todo = lines(robot, args.lines, args.seed)
    for ln in todo:  # warm up (compiled code, caches) on the first line that plans both ways
        if attempt(robot, ln["reachable"], None)[0] and attempt(robot, ln["reachable"], free)[0]:
            break
    rows = [
        f"CPU: {cpu_name()} ({len(__import__('os').sched_getaffinity(0))} cores available)",
        f"Python {sys.version.split()[0]}, {versions(('numpy', 'scipy', 'toppra', 'ruckig'))}",
        "",
        f"{args.lines} straight lines of {ROBOT} (10-30 cm, seed {args.seed}, densified); "
        "planning time median / p95 [ms] of the plans that succeeded",
        f"  {'orientation':<11} {'roll':<6} {'planned':>9}  {'time':>19}  "
        f"{'free/fixed (both plan)':>24}  failures",
    ]
    for name in ("random", "reachable"):
        res = {label: [attempt(robot, ln[name], p) for ln in todo]
               for label, p in (("fixed", None), ("free", free))}  # fmt: skip
        both = [i for i in range(len(todo)) if res["fixed"][i][0] and res["free"][i][0]]
        ratio = [res["free"][i][1] / res["fixed"][i][1] for i in both]
        for label, r in res.items():
            ok = [t for planned, t, _ in r if planned]
            kinds: dict[str, int] = {}
            for planned, _, kind in r:
                if not planned:
                    kinds[kind] = kinds.get(kind, 0) + 1
            rat = (f"{np.median(ratio):6.2f} (n = {len(both)}, p95 {np.percentile(ratio, 95):.2f})"
                   if label == "free" and ratio else "")  # fmt: skip
            fails = ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())) or "-"
            share = f"{len(ok):3d}/{len(r):<3d} {100 * len(ok) / len(r):5.1f} %"
            rows.append(f"  {name:<11} {label:<6} {share}  {ms(ok)}  {rat:>24}  {fails}")
    rows += ["", *bench_same_lines(robot, free, args)]
    print("\n".join(rows))


def bench_same_lines(robot: hiika.Robot, free: Process, args: argparse.Namespace) -> list[str]:
    """Free vs fixed on lines that plan with the orientation fixed (see the module)."""
    picked, drawn = [], 0
    for ln in lines(robot, 20000, args.seed + 1):
        drawn += 1
        if attempt(robot, ln["reachable"], None)[0]:
            picked.append(ln["reachable"])
            if len(picked) == args.fixed_lines:
                break
    fixed_t, free_t, ratio = [], [], []
    for W in picked:
        f = [attempt(robot, W, None) for _ in range(args.repeats)]
        r = [attempt(robot, W, free) for _ in range(args.repeats)]
        fixed_t.append(float(np.median([t for _, t, _ in f])))
        if all(ok for ok, _, _ in r):
            free_t.append(float(np.median([t for _, t, _ in r])))
            ratio.append(free_t[-1] / fixed_t[-1])
    rat = (f"{np.median(ratio):.2f} (p95 {np.percentile(ratio, 95):.2f}, max {max(ratio):.2f})"
           if ratio else "-")  # fmt: skip
    return [f"lines that plan with the orientation fixed ({len(picked)} of {drawn} drawn, seed "
            f"{args.seed + 1}; median of {args.repeats} plans per line) [ms]:",
            f"  fixed {ms(fixed_t)}   free {ms(free_t)}   free plans {len(free_t)}/{len(picked)}"
            f"   free/fixed per line {rat}"]  # fmt: skip


if __name__ == "__main__":
    main()
