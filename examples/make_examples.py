"""Write the example requests of examples/ deterministically: ``python examples/make_examples.py``.

``--out DIR`` writes them elsewhere (the tests regenerate them into a temporary directory and
compare bytes); names (``square circle helix near_singular``) restrict it to those files.

Each path is placed where the paper arm (preset "paper-arm") follows it within its joint limits.
The placement is found numerically with the IK and the planner's own branch selection: a grid over
the path's centre and the tool's yaw about the vertical, a cheap pre-check of a few poses, then
the full check (every Cartesian sample solved, one continuous in-limit branch sequence) ranked by
the smallest distance of any joint to its limits along the path. The tool's z-axis points along
+Z (world up) when some placement works; otherwise the tilt from +Z grows in steps until one does,
which is the orientation nearest to +Z that works.

Outputs: square.json (the paper's experiment: a 0.2 m square of 100 points, constant
orientation, ``densify: false``), circle.json, helix.json and near_singular.json (a path reaching
within 0.05 rad of the stretched arm, q4 = 0).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import hiika
from hiika import Robot, forward_kinematics, load_robot
from planner import pose_to_dict
from planner.ladder import expand_candidates
from planner.path import sample_path
from planner.selection import SelectionError, select_dp

HERE = Path(__file__).resolve().parent
ROBOT = "paper-arm"
#: Decimals of the waypoints written (1 nm, 1e-9 of a quaternion component): the files read well
#: and stay byte-identical when FK's last bit changes (a refactoring, another BLAS kernel).
DECIMALS = 10


def rot_z(a: float) -> np.ndarray:
    """Rotation about z, shape (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(a: float) -> np.ndarray:
    """Rotation about x, shape (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def poses(points: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Poses (n, 4, 4) at points (n, 3) [m] with rotation R (3, 3) or (n, 3, 3)."""
    T = np.tile(np.eye(4), (points.shape[0], 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = points
    return T


def square_points(side: float = 0.2, n: int = 100) -> np.ndarray:
    """n points evenly around a square of the given side in the xy-plane, centred at 0, (n, 3).

    The corners are points 0, n/4, n/2, 3n/4, so that no corner is cut.
    """
    s = np.arange(n) * (4.0 * side / n)
    edge, u = np.divmod(s, side)
    h = side / 2
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]])
    e = edge.astype(int)
    xy = corners[e] + (corners[e + 1] - corners[e]) * (u / side)[:, None]
    return np.column_stack([xy, np.zeros(n)])


def circle_points(radius: float = 0.1, n: int = 73) -> np.ndarray:
    """A closed circle in the xy-plane (first point = last point), (n, 3)."""
    a = np.linspace(0.0, 2 * np.pi, n)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)])


def helix_points(radius: float = 0.06, turns: float = 2.0, height: float = 0.08,
                 n: int = 97) -> np.ndarray:  # fmt: skip
    """A helix about z, centred at 0 in height, (n, 3)."""
    a = np.linspace(0.0, 2 * np.pi * turns, n)
    z = np.linspace(-height / 2, height / 2, n)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), z])


def tool_rotation(yaw: float, tilt: float = 0.0, tilt_dir: float = 0.0) -> np.ndarray:
    """Tool rotation: z-axis tilted by ``tilt`` from +Z towards azimuth ``tilt_dir``, then yaw."""
    return rot_z(tilt_dir) @ rot_x(tilt) @ rot_z(-tilt_dir) @ rot_z(yaw)


def margin_along(robot: Robot, T: np.ndarray, densify: bool) -> float:
    """Smallest normalised joint-limit margin along the planned branch, or -1 if infeasible."""
    path = sample_path(T, densify=densify)
    r = hiika.solve_ik(robot, path.poses)
    lad = expand_candidates(r.q, r.exists, r.within_limits, robot.q_min, robot.q_max,
                            singular=r.singular)  # fmt: skip
    try:
        sel = select_dp(lad, robot.v_max)
    except SelectionError:
        return -1.0
    span = robot.q_max - robot.q_min
    return float(np.min(np.minimum(sel.q - robot.q_min, robot.q_max - sel.q) / span))


#: Orientations of the shape's plane: (azimuth, elevation) of its rotation; elevation 0 keeps the
#: shape horizontal, 90 degrees stands it up in a vertical plane.
PLANES = [(0.0, 0.0), (np.pi / 4, 0.0)] + [
    (np.deg2rad(a), np.pi / 2) for a in range(0, 180, 30)
]


def search(robot: Robot, shape: np.ndarray, *, densify: bool, samples: int = 20000,
           min_margin: float = 0.03, seed: int = 0) -> tuple[np.ndarray, float, dict]:  # fmt: skip
    """Placement of a shape (k, 3) [m] whose constant tool orientation is nearest to +Z.

    Seeded random configurations in the inner 80 % of the joint ranges are sorted by the angle
    between their tool z-axis and +Z; for each, in that order, the shape is centred at the tool
    point with the tool's orientation, in each of :data:`PLANES`; 16 probe poses are solved in
    one batch, and the first placement whose whole path has one continuous branch with every
    joint at least ``min_margin`` of its range from its limits wins.

    Returns:
        The poses (k, 4, 4), the margin, and the placement parameters.
    """
    rng = np.random.default_rng(seed)
    span = robot.q_max - robot.q_min
    q = rng.uniform(robot.q_min + 0.1 * span, robot.q_max - 0.1 * span, (samples, 6))
    T = forward_kinematics(robot, q)
    tilt = np.arccos(np.clip(T[:, 2, 2], -1.0, 1.0))
    order = np.argsort(tilt, kind="stable")
    probe = shape[np.linspace(0, shape.shape[0] - 1, 16).astype(int)]
    rots = [rot_z(az) @ rot_x(el) for az, el in PLANES]
    for lo in range(0, samples, 256):
        idx = order[lo:lo + 256]
        P = np.stack([T[i, :3, 3] + probe @ Rs.T for i in idx for Rs in rots])
        R = np.repeat(T[idx, :3, :3], len(rots), axis=0)
        Tp = np.tile(np.eye(4), (P.shape[0], P.shape[1], 1, 1))
        Tp[:, :, :3, :3] = R[:, None]
        Tp[:, :, :3, 3] = P
        r = hiika.solve_ik(robot, Tp.reshape(-1, 4, 4))
        ok = r.within_limits.any(axis=1).reshape(P.shape[0], P.shape[1]).all(axis=1)
        for c in np.flatnonzero(ok):
            i, pl = idx[c // len(rots)], c % len(rots)
            Tc = poses(T[i, :3, 3] + shape @ rots[pl].T, T[i, :3, :3])
            m = margin_along(robot, Tc, densify)
            if m >= min_margin:
                Tc, m = refine(robot, shape @ rots[pl].T, Tc, m, densify, min_margin)
                info = {"tool_z_tilt_from_up_rad": round(float(np.arccos(Tc[0, 2, 2])), 4),
                        "centre": Tc[:, :3, 3].mean(axis=0).round(4).tolist(),
                        "plane_deg": [round(float(np.rad2deg(a)), 1) for a in PLANES[pl]]}
                return Tc, m, info  # fmt: skip
    raise RuntimeError("no placement found")


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(axis * angle).as_matrix()


def refine(robot: Robot, shape: np.ndarray, T: np.ndarray, margin: float, densify: bool,
           min_margin: float, step: float = 0.02) -> tuple[np.ndarray, float]:  # fmt: skip
    """Tilt the tool towards +Z in steps while some nearby centre still works.

    Args:
        robot: The arm.
        shape: The placed shape relative to its centre, (k, 3) [m].
        T: A working placement, (k, 4, 4).
        margin: Its joint margin.
        densify: Whether the request densifies.
        min_margin: Smallest acceptable margin.
        step: Tilt step [rad].
    """
    offsets = np.array([[x, y, z] for x in (-0.04, -0.02, 0.0, 0.02, 0.04)
                        for y in (-0.04, -0.02, 0.0, 0.02, 0.04)
                        for z in (-0.04, -0.02, 0.0, 0.02, 0.04)])  # fmt: skip
    offsets = offsets[np.argsort(np.linalg.norm(offsets, axis=1), kind="stable")]
    probe = np.linspace(0, shape.shape[0] - 1, 16).astype(int)
    while True:
        R = T[0, :3, :3]
        z = R[:, 2]
        axis = np.cross(z, [0.0, 0.0, 1.0])
        if np.linalg.norm(axis) < 1e-9:
            return T, margin
        angle = min(step, float(np.arccos(np.clip(z[2], -1.0, 1.0))))
        R2 = _axis_rotation(axis / np.linalg.norm(axis), angle) @ R
        centre = T[:, :3, 3].mean(axis=0) - shape.mean(axis=0)
        cands = [poses(centre + o + shape, R2) for o in offsets]
        Tp = np.stack([c[probe] for c in cands])
        r = hiika.solve_ik(robot, Tp.reshape(-1, 4, 4))
        ok = r.within_limits.any(axis=1).reshape(len(cands), probe.size).all(axis=1)
        best = None
        for c in np.flatnonzero(ok):
            m = margin_along(robot, cands[c], densify)
            if m >= min_margin:
                best = (cands[c], m)
                break
        if best is None:
            return T, margin
        T, margin = best


def waypoint(T: np.ndarray) -> dict:
    """The waypoint of pose T (4, 4) [m] in the request layout, rounded to :data:`DECIMALS`."""
    return {part: {k: round(v, DECIMALS) for k, v in values.items()}
            for part, values in pose_to_dict(T).items()}  # fmt: skip


def request(T: np.ndarray, *, densify: bool, **extra) -> dict:
    """A request in the JSON layout of planner.request."""
    r = {"robot": ROBOT, "waypoints": [waypoint(t) for t in T]}
    r["interpolation"] = {"densify": densify}
    r.update(extra)
    return r


def near_singular(robot: Robot, offset: float = 0.05) -> tuple[np.ndarray, float, dict]:
    """A V-shaped path that reaches within ``offset`` rad of the stretched arm (q4 = 0).

    With the arm stretched, axes 3 and 5 are collinear (q3 and q5 coupled) and the wrist centre
    is at full reach: the singular set is the boundary of the workspace, so a path can come near
    it but not cross it. The path starts inside, runs out to the pose of a configuration with
    q4 = ``offset`` and returns inside along another direction (3 waypoints, densified). The
    configuration is searched over a few seeded mid-range configurations; the first whose path
    has a continuous in-limit branch is taken.
    """
    rng = np.random.default_rng(1)
    span = robot.q_max - robot.q_min
    g = robot.geometry
    for _ in range(200):
        q = rng.uniform(robot.q_min + 0.2 * span, robot.q_max - 0.2 * span)
        q[3] = offset
        T0 = forward_kinematics(robot, q)
        out = T0[:3, 3] - (robot.T_world_base[:3, :3] @ g.shoulder + robot.T_world_base[:3, 3])
        out /= np.linalg.norm(out)
        side = np.cross(out, [0.0, 0.0, 1.0])
        side /= np.linalg.norm(side)
        pts = T0[:3, 3] + np.array([-0.08 * out + 0.06 * side, np.zeros(3),
                                    -0.08 * out - 0.06 * side])  # fmt: skip
        T = poses(pts, T0[:3, :3])
        m = margin_along(robot, T, True)
        if m > 0.02:
            return T, m, {"q_near": q.round(4).tolist()}
    raise RuntimeError("no near-singular path found")


def main(argv: list[str] | None = None) -> None:
    """Write the request files (all four, or those named) into ``--out`` (default: examples/)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=HERE, help="directory to write into")
    ap.add_argument("names", nargs="*", metavar="NAME",
                    help=f"examples to write: {', '.join(MAKERS)} (default: all)")  # fmt: skip
    args = ap.parse_args(argv)
    unknown = [n for n in args.names if n not in MAKERS]
    if unknown:
        ap.error(f"unknown example {', '.join(unknown)}; known: {', '.join(MAKERS)}")
    robot = load_robot(ROBOT)
    for name in args.names or list(MAKERS):
        req, m, info = MAKERS[name](robot)
        (args.out / f"{name}.json").write_text(json.dumps(req, indent=1) + "\n")
        print(f"{name}.json: {len(req['waypoints'])} waypoints, joint margin {m:.3f}, {info}")


def make_square(robot: Robot) -> tuple[dict, float, dict]:
    """The paper's experiment: a 0.2 m square of 100 points, taken as the path."""
    T, m, info = search(robot, square_points(), densify=False)
    return request(T, densify=False), m, info


def make_circle(robot: Robot) -> tuple[dict, float, dict]:
    """A closed circle, densified."""
    T, m, info = search(robot, circle_points(), densify=True)
    return request(T, densify=True), m, info


def make_helix(robot: Robot) -> tuple[dict, float, dict]:
    """A helix from the robot's home configuration: the plan adds an approach move."""
    T, m, info = search(robot, helix_points(), densify=True)
    start = {"positions": robot.home.tolist()}
    return request(T, densify=True, start=start), m, info


def make_near_singular(robot: Robot) -> tuple[dict, float, dict]:
    """A V-shaped path near the stretched arm."""
    T, m, info = near_singular(robot)
    return request(T, densify=True), m, info


#: Each example file by name, and the function that makes its request.
MAKERS = {"square": make_square, "circle": make_circle, "helix": make_helix,
          "near_singular": make_near_singular}  # fmt: skip


if __name__ == "__main__":
    main()
