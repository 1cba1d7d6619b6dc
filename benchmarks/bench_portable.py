"""What portable compiled code costs: the IK kernels compiled for the host CPU against the same
kernels compiled for a baseline (``NUMBA_CPU_NAME=generic``, what the image ships), in one run.

Usage: python benchmarks/bench_portable.py [--n 5000] [--calls 300] [--repeat 7]
       [--cpus host generic x86-64-v3]

Each CPU name runs in its own process (numba reads NUMBA_CPU_NAME at import) with its own fresh
NUMBA_CACHE_DIR, so every variant compiles from scratch; the processes run one after the other
and time the same seeded poses of the paper arm: the batch (``solve_ik`` of n poses, per pose)
and calls of 100 poses (the planner's typical call), as CPU time (time.process_time, robust on a
shared machine), medians over the repeats. The table gives each variant's ratio to the host's.
Nothing here asserts anything about time.

A name other than "host" and "generic" (e.g. x86-64-v3) is passed as NUMBA_CPU_NAME alone:
numba then still compiles for the host's features unless NUMBA_CPU_FEATURES says otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from machine import cpu_name  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

#: Run in each child process: compile, then time; prints one JSON line.
CHILD = """
import json, sys, time
import numpy as np
import hiika
n, calls, repeat = (int(a) for a in sys.argv[1:4])
robot = hiika.load_robot("paper-arm")
rng = np.random.default_rng(2026)
q = rng.uniform(robot.q_min, robot.q_max, (n, 6))
T = hiika.forward_kinematics(robot, q)
t0 = time.process_time()
hiika.warm_up(robot)
compile_s = time.process_time() - t0
out = {"compile_s": compile_s}
for method in ("hiika", "analytic"):
    batch, call = [], []
    for _ in range(repeat):
        t = time.process_time()
        hiika.solve_ik(robot, T, method=method)
        batch.append((time.process_time() - t) / n * 1e6)
        t = time.process_time()
        for k in range(calls):
            hiika.solve_ik(robot, T[(k * 100) % (n - 100):][:100], method=method)
        call.append((time.process_time() - t) / calls * 1e3)
    out[method] = {"batch_us": float(np.median(batch)), "call_ms": float(np.median(call))}
import numba
out["cpu"] = numba.config.CPU_NAME or "host"
print(json.dumps(out))
"""


def run_variant(cpu: str, n: int, calls: int, repeat: int) -> dict:
    """One child process for ``cpu`` ("host": NUMBA_CPU_NAME unset), with a fresh cache."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")}
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
        if cpu != "host":
            env["NUMBA_CPU_NAME"] = cpu
        p = subprocess.run([sys.executable, "-c", CHILD, str(n), str(calls), str(repeat)],
                           env=env, capture_output=True, text=True, check=True)  # fmt: skip
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=5_000, help="poses of the batch")
    ap.add_argument("--calls", type=int, default=300, help="calls of 100 poses per repeat")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--cpus", nargs="+", default=["host", "generic"])
    args = ap.parse_args()
    cpus = ["host", *[c for c in args.cpus if c != "host"]]
    results = {c: run_variant(c, args.n, args.calls, args.repeat) for c in cpus}
    print(f"# {cpu_name()}; n = {args.n} poses, {args.calls} calls of 100 poses, "
          f"{args.repeat} repeats; CPU time, medians; ratio = variant / host")  # fmt: skip
    head = ("compiled for", "compile [s]", "hiika batch [us/pose]", "ratio",
            "analytic batch [us/pose]", "ratio", "hiika call [ms]", "ratio",
            "analytic call [ms]", "ratio")  # fmt: skip
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    base = results["host"]
    for cpu, r in results.items():
        cells = [cpu, f"{r['compile_s']:.1f}"]
        for method, key in (("hiika", "batch_us"), ("analytic", "batch_us"),
                            ("hiika", "call_ms"), ("analytic", "call_ms")):  # fmt: skip
            cells += [f"{r[method][key]:.3g}", f"{r[method][key] / base[method][key]:.2f}"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
