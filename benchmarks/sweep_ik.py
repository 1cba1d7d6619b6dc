"""Completeness sweep: random and near-singular poses, every slot filled, every solution exact.

Usage: python benchmarks/sweep_ik.py [--seeds 21 22 23 24] [--n 20000] [--near 2000]

For each seed: n random configurations inside the paper arm's limits plus `near` drawn close to
each singular set (and to two at once), mapped by FK; reports the empty slots and the largest
FK errors per method. Slow (a few seconds per seed): a sweep, not a test.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import hiika  # noqa: E402
from tests.hiika.conftest import near_singular  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, nargs="+", default=[21, 22, 23, 24])
    ap.add_argument("--n", type=int, default=20_000)
    ap.add_argument("--near", type=int, default=2_000)
    args = ap.parse_args()
    robot = hiika.load_robot("paper-arm")
    print("| seed | set | poses | method | empty slots | max pos err [m] | max ori err [rad] |")
    print("|---|---|---:|---|---:|---:|---:|")
    for seed in args.seeds:
        rng = np.random.default_rng(seed)
        groups = {"random": rng.uniform(robot.q_min, robot.q_max, size=(args.n, 6))}
        groups.update(near_singular(robot, args.near, seed))
        for name, q in groups.items():
            T = hiika.forward_kinematics(robot, q)
            for method in ("hiika", "analytic"):
                res = hiika.solve_ik(robot, T, method=method)
                print(f"| {seed} | {name} | {q.shape[0]} | {method} | {int((~res.exists).sum())} "
                      f"| {np.nanmax(res.position_error):.1e} "
                      f"| {np.nanmax(res.orientation_error):.1e} |")


if __name__ == "__main__":
    main()
