"""``python -m hiika``: solve the paper's test poses with every method and print a table.

The paper's Table 3 poses are given in a world frame that is not the DH base frame (and pose 1's
printed approach vector has a sign typo), so the targets are the FK of the joint vectors its
Table 5 reports, plus the arm's initial configuration (Table 2), which lies within the limits.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from . import forward_kinematics, load_robot, slot_name, solve_ik

# Table 5, first HIIKA row of each pose [rad]; Table 2's initial configuration [deg].
POSES = {
    "pose-1": [1.0466, 1.5448, 1.6129, 1.0472, -1.0909, -1.5502],
    "pose-2": [1.0460, 1.5324, 1.6331, 1.0472, -1.1119, -1.5402],
    "initial": list(np.deg2rad([90, 90, 90, 0, -90, -90])),
}


def main(argv: list[str] | None = None) -> int:
    """Print, per pose and method, the solutions, limits, errors and time."""
    ap = argparse.ArgumentParser(prog="python -m hiika", description=__doc__)
    ap.add_argument("--robot", default="paper-arm")
    ap.add_argument("--repeat", type=int, default=20, help="timing repetitions per solve")
    args = ap.parse_args(argv)
    robot = load_robot(args.robot)
    print(f"robot {robot.name}: {robot.description}")
    print("errors: FK of each solution against the target; position of the tool point [m],")
    print("orientation angle [deg]; 'paper' is Algorithm 1 with Table 4's parameters.\n")
    head = f"{'pose':8} {'method':9} {'sol':>3} {'in lim':>6} {'max pos err':>12} "
    head += f"{'max ori err':>12} {'median ms':>10}"
    print(head)
    print("-" * len(head))
    for name, q in POSES.items():
        T = forward_kinematics(robot, np.array(q))
        for method in ("hiika", "analytic", "paper"):
            times = []
            for _ in range(args.repeat if method != "paper" else max(1, args.repeat // 5)):
                t0 = time.perf_counter()
                res = solve_ik(robot, T, method=method)
                times.append(time.perf_counter() - t0)
            pe = np.nanmax(res.position_error) if res.n_solutions else float("nan")
            oe = np.rad2deg(np.nanmax(res.orientation_error)) if res.n_solutions else float("nan")
            print(
                f"{name:8} {method:9} {res.n_solutions:3d} {int(res.within_limits.sum()):6d} "
                f"{pe:12.2e} {oe:12.2e} {1e3 * np.median(times):10.2f}"
            )
        res = solve_ik(robot, T)
        for slot in np.nonzero(res.exists)[0]:
            mark = "within limits" if res.within_limits[slot] else ""
            qs = " ".join(f"{v:8.4f}" for v in res.q[slot])
            print(f"    {slot_name(int(slot)):26} [{qs}] {mark}")
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
