"""Command line: ``python -m planner plan FILE.json [-o OUT.json] [--plot OUT.png]``.

Plans the request in FILE.json, prints a short summary (duration, waypoints, stage times,
utilisation) and writes the trajectory as JSON (``-o``) and a plot of the joint positions,
velocities, accelerations and jerks (``--plot``, matplotlib).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from .document import LAYOUTS, trajectory_to_dict
from .plan import plan
from .request import parse_request
from .types import InvalidRequest, PlanningError, Trajectory, format_loc


def summary(traj: Trajectory, name: str) -> str:
    """A few lines for a person: duration, waypoints, stage times, utilisation, warnings."""
    d = traj.diagnostics
    lines = [
        f"{name}: {traj.waypoint_times.size} waypoints, {d.path_samples} path samples, "
        f"{traj.times.size} output samples",
        f"duration {d.duration:.3f} s (time-optimal path {d.time_optimal_duration:.3f} s, "
        f"ratio {d.duration_ratio:.3f})",
        "stage times [ms]: "
        + ", ".join(f"{k} {1e3 * v:.1f}" for k, v in d.stage_times.items())
        + f"; total {1e3 * sum(d.stage_times.values()):.1f}",
        f"deviation from the path: {1e3 * d.max_deviation_position:.3f} mm, "
        f"{d.max_deviation_rotation:.2e} rad",
    ]
    for key, u in d.utilisation.items():
        lines.append(f"peak {key:<12} / limit: " + " ".join(f"{x:5.3f}" for x in u))
    lines.append("branches at the waypoints: " + " ".join(str(int(b)) for b in
                                                          np.unique(traj.branches)))  # fmt: skip
    if traj.tool_speeds.size:
        lines.append(f"tool speed: peak {1e3 * float(np.max(traj.tool_speeds)):.1f} mm/s")
    for s in d.segment_speeds:
        if s.limited_by is not None:
            by = s.limited_by if s.joint is None else f"joint {s.joint + 1} {s.limited_by}"
            lines.append(f"segment {s.segment}: reached {1e3 * s.reached:.1f} mm/s of "
                         f"{1e3 * (s.requested or 0.0):.1f} mm/s (limited by {by})")  # fmt: skip
    for b in d.blends:
        lines.append(f"blend at waypoint {b.waypoint}: radius {1e3 * b.radius:.2f} mm "
                     f"(asked {1e3 * b.requested:.2f}), deviation {1e3 * b.deviation:.3f} mm")
    lines += [f"warning: {w}" for w in d.warnings]
    return "\n".join(lines)


def plot(traj: Trajectory, path: Path) -> None:
    """Write a PNG of positions, velocities, accelerations and jerks against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    series = [
        (traj.positions, "position [rad]"),
        (traj.velocities, "velocity [rad/s]"),
        (traj.accelerations, "acceleration [rad/s^2]"),
        (traj.jerks, "jerk [rad/s^3]"),
    ]
    for ax, (y, label) in zip(axes, series, strict=True):
        for j in range(y.shape[1]):
            ax.plot(traj.times, y[:, j], label=traj.joint_names[j], lw=1)
        for t in traj.waypoint_times:
            ax.axvline(t, color="0.85", lw=0.5, zorder=0)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=6, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 1.25))
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 planning error, 2 bad input).

    The request is validated by the schema the HTTP service uses (:mod:`planner.request`); a
    rejected request, or a failed plan, prints one line per fault with its location (``at
    waypoints[3].orientation (quaternion_norm): ...``).
    """
    parser = argparse.ArgumentParser(prog="python -m planner", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="plan a request file")
    p.add_argument("file", type=Path, help="request JSON")
    p.add_argument("-o", "--output", type=Path, help="write the trajectory JSON here")
    p.add_argument("--layout", choices=LAYOUTS, default="columns")
    p.add_argument("--plot", type=Path, help="write a PNG plot here")
    p.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    try:
        data = json.loads(args.file.read_text())
    except (OSError, json.JSONDecodeError) as err:
        print(f"error: cannot read {args.file}: {err}", file=sys.stderr)
        return 2
    try:
        req = parse_request(data)
        traj = plan(req.robot, req.waypoints, options=req.options, limits=req.limits,
                    start=req.start,
                    process=req.process)  # fmt: skip
    except PlanningError as err:
        # One line per fault, located as the HTTP service locates it (without "body").
        what = "is not a valid plan request" if isinstance(err, InvalidRequest) else (
            f"cannot be planned ({err.reason})")
        print(f"error: {args.file} {what}:", file=sys.stderr)
        for loc, kind, msg in err.errors:
            print(f"  at {format_loc(loc)} ({kind}): {msg}", file=sys.stderr)
        return 2 if isinstance(err, InvalidRequest) else 1
    print(summary(traj, args.file.name))
    if args.output:
        args.output.write_text(json.dumps(trajectory_to_dict(traj, args.layout), allow_nan=False))
        print(f"wrote {args.output}")
    if args.plot:
        plot(traj, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
