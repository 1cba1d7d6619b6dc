"""Write the example requests of examples/ deterministically: ``python examples/make_examples.py``.

``--out DIR`` writes them elsewhere (the tests regenerate them into a temporary directory and
compare bytes); names (``square circle helix near_singular square_tool_up sealant_bead``)
restrict it to those files.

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

Two examples of process paths leave the rotation about the tool's z axis free
(``orientation_tolerance: {"about_tool_z": pi}``); their placements are searched with that
freedom (:func:`roll_chain`: every sample has an in-limit solution at one of 36 rolls, and the
roll and the joints change continuously from sample to sample):

- square_tool_up.json: the paper's square with the tool pointing straight up (+Z), which no
  placement reaches with a fixed orientation;
- sealant_bead.json: a bead of sealant around a 0.2 m x 0.12 m rectangle on a horizontal part,
  the nozzle pointing down, 50 mm/s on every segment, corners blended within 5 mm.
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
from planner.redundancy import RollGrid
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
    """Write the request files (all, or those named) into ``--out`` (default: examples/)."""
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


#: Rolls about the tool's z axis tried per sample by the free-roll search, and the largest
#: change of the roll between consecutive samples [roll steps]: the planner's own grid
#: (planner.redundancy.RollGrid: every 10 degrees, one step), so that a placement found here
#: has its chain on the grid the planner searches.
ROLLS = round(2 * np.pi / RollGrid().resolution)
ROLL_WINDOW = RollGrid().window
#: Largest change of any joint between consecutive samples of a free-roll chain [rad].
MAX_JOINT_STEP = 0.5
#: Joint-limit margins tried, largest first, by :func:`free_roll_margin` (share of each range).
MARGINS = (0.1, 0.08, 0.06, 0.05, 0.04, 0.03, 0.02, 0.01, 0.005, 0.0)


def roll_ladder(robot: Robot, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every IK solution of poses T (n, 4, 4) turned by each of :data:`ROLLS` rolls about tool z.

    Returns:
        The joint vectors (n, ROLLS, 8, 6) [rad] and each one's smallest normalised distance to
        a joint limit (n, ROLLS, 8), -1 where there is no in-limit solution.
    """
    n = T.shape[0]
    Tr = np.repeat(T[:, None], ROLLS, axis=1)
    turn = np.stack([rot_z(a) for a in np.arange(ROLLS) * (2 * np.pi / ROLLS)])
    Tr[:, :, :3, :3] = T[:, None, :3, :3] @ turn[None]
    r = hiika.solve_ik(robot, Tr.reshape(-1, 4, 4))
    q = r.q.reshape(n, ROLLS, 8, 6)
    span = robot.q_max - robot.q_min
    margin = np.min(np.minimum(q - robot.q_min, robot.q_max - q) / span, axis=3)
    return q, np.where(r.within_limits.reshape(n, ROLLS, 8), margin, -1.0)


def roll_chain(q: np.ndarray, margin: np.ndarray, v_max: np.ndarray,
               min_margin: float) -> tuple[float, np.ndarray] | None:  # fmt: skip
    """The least time-like chain of (roll, branch slot) through a roll ladder, or None.

    A dynamic programme over the samples: from sample i-1 to i the roll changes by at most
    :data:`ROLL_WINDOW` steps (cyclically) and every joint by at most :data:`MAX_JOINT_STEP`;
    only solutions with ``margin >= min_margin`` are used; the step cost is
    ``max_j |dq_j| / v_max_j`` (the planner's time-like cost).

    Args:
        q: Joint vectors (n, ROLLS, 8, 6) [rad] (:func:`roll_ladder`).
        margin: Their joint-limit margins (n, ROLLS, 8).
        v_max: Joint velocity limits (6,) [rad/s].
        min_margin: Smallest margin allowed.

    Returns:
        The chain's cost [s] and its roll index per sample (n,), or None when there is none.
    """
    n, k, s, _ = q.shape
    prev = (np.arange(k)[:, None] + np.arange(-ROLL_WINDOW, ROLL_WINDOW + 1)[None, :]) % k
    cost = np.where(margin[0] >= min_margin, 0.0, np.inf)
    back = []
    for i in range(1, n):
        dq = np.abs(q[i][:, None, None] - q[i - 1][prev][:, :, :, None])  # (k, d, s', s, 6)
        step = np.max(dq / v_max, axis=4)
        ok = (np.max(dq, axis=4) <= MAX_JOINT_STEP) & (margin[i] >= min_margin)[:, None, None]
        total = np.where(ok, cost[prev][:, :, :, None] + step, np.inf).reshape(k, -1, s)
        best = np.argmin(total, axis=1)
        cost = np.take_along_axis(total, best[:, None], axis=1)[:, 0]
        back.append(best)
        if not np.isfinite(cost).any():
            return None
    rk, slot = np.unravel_index(int(np.argmin(cost)), cost.shape)
    total_cost = float(cost[rk, slot])
    rolls = [int(rk)]
    for best in back[::-1]:
        d, slot = divmod(int(best[rk, slot]), s)
        rk = int(prev[rk, d])
        rolls.append(rk)
    return total_cost, np.array(rolls[::-1])


def free_roll_margin(robot: Robot, T: np.ndarray, densify: bool) -> tuple[float, float, np.ndarray]:
    """Largest margin of :data:`MARGINS` at which the path has a free-roll chain, -1 if none.

    Returns:
        The margin, the chain's cost [s] and its roll per path sample [rad] (inf and empty
        without a chain).
    """
    q, margin = roll_ladder(robot, sample_path(T, densify=densify).poses)
    for m in MARGINS:
        chain = roll_chain(q, margin, robot.v_max, m)
        if chain is not None:
            return m, chain[0], chain[1] * (2 * np.pi / ROLLS)
    return -1.0, np.inf, np.zeros(0)


def square_tool_up_search(robot: Robot, side: float = 0.2, step: float = 0.02,
                          candidates: int = 8) -> tuple[np.ndarray, float, dict]:  # fmt: skip
    """Placement of the paper's square, horizontal, the tool straight up, the roll free.

    Layer by layer from below (z from -0.6 m in ``step``), a map of the tool points of a
    ``step`` grid over [-0.6, 0.6]^2 that some roll reaches within the limits; the squares
    (sides along x and y) whose perimeter grid points are all in the map get the full check
    (:func:`free_roll_margin`, the 100 waypoints of :func:`square_points`) in grid order; in the
    first layer with any chain, of its first ``candidates`` chains the one with the largest
    margin and then the least cost wins.

    Returns:
        The poses (100, 4, 4), with the constant orientation RotZ of the chain's first roll,
        the margin, and the placement parameters.
    """
    g = np.arange(-0.6, 0.6 + step / 2, step)
    n, k = g.size, int(round(side / step))
    X, Y = np.meshgrid(g, g, indexing="ij")
    edge = np.arange(k)
    ring = np.concatenate([np.column_stack([edge, 0 * edge]), np.column_stack([k + 0 * edge, edge]),
                           np.column_stack([k - edge, k + 0 * edge]),
                           np.column_stack([0 * edge, k - edge])])  # fmt: skip
    for z in g:
        P = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])
        _, margin = roll_ladder(robot, poses(P, np.eye(3)))
        reach = (margin.max(axis=(1, 2)) >= 0.0).reshape(n, n)
        found = []
        for a in range(n - k):
            for b in range(n - k):
                if not reach[a + ring[:, 0], b + ring[:, 1]].all():
                    continue
                centre = np.array([g[a] + side / 2, g[b] + side / 2, z])
                T = poses(centre + square_points(side), np.eye(3))
                m, cost, rolls = free_roll_margin(robot, T, False)
                if m >= 0.0:
                    found.append((m, -cost, -len(found), centre, rolls))
                    if len(found) == candidates:
                        break
            if len(found) == candidates:
                break
        if found:
            m, _, _, centre, rolls = max(found, key=lambda f: f[:3])
            T = poses(centre + square_points(side), rot_z(float(rolls[0])))
            info = {"centre": centre.round(4).tolist(), "chains_in_layer": len(found),
                    "roll_deg_range": [round(float(np.rad2deg(v)), 1)
                                       for v in (np.unwrap(rolls).min(),
                                         np.unwrap(rolls).max())]}  # fmt: skip
            return T, m, info
    raise RuntimeError("no placement of the square with the tool up")


def free_roll_search(robot: Robot, shape: np.ndarray, tool_z: np.ndarray, *, densify: bool,
                     yaws: tuple[float, ...] = (0.0,), candidates: int = 6,
                     samples: int = 20000,
                     seed: int = 0) -> tuple[np.ndarray, float, dict]:  # fmt: skip
    """Placement of a horizontal shape (k, 3) [m], the tool's z axis along ``tool_z``, free roll.

    Seeded random configurations in the inner 90 % of the joint ranges are sorted by the angle
    between their tool z axis and ``tool_z``; the shape (turned by each of ``yaws`` about the
    vertical) is centred at each one's tool point. 16 probe poses x :data:`ROLLS` rolls are
    solved in one batch per 64 configurations; a candidate whose every probe has an in-limit
    solution at some roll gets the full check (:func:`free_roll_margin`). Of the first
    ``candidates`` that have a chain, the one with the largest margin wins (the first on ties).

    Returns:
        The poses (k, 4, 4) with a constant orientation (the chain's roll at the first sample),
        the margin, and the placement parameters.
    """
    rng = np.random.default_rng(seed)
    span = robot.q_max - robot.q_min
    q = rng.uniform(robot.q_min + 0.05 * span, robot.q_max - 0.05 * span, (samples, 6))
    T = forward_kinematics(robot, q)
    order = np.argsort(-(T[:, :3, 2] @ tool_z), kind="stable")
    axis = np.cross([0.0, 0.0, 1.0], tool_z)
    if np.linalg.norm(axis) < 1e-9:
        R0 = np.eye(3) if tool_z[2] > 0 else rot_x(np.pi)
    else:
        R0 = _axis_rotation(axis / np.linalg.norm(axis), float(np.arccos(tool_z[2])))
    shapes = [shape @ rot_z(y).T for y in yaws]
    probe = np.linspace(0, shape.shape[0] - 1, 16).astype(int)
    found: list[tuple[float, int, np.ndarray, int, np.ndarray]] = []
    for lo in range(0, samples, 64):
        idx = order[lo:lo + 64]
        P = np.stack([T[i, :3, 3] + sh[probe] for i in idx for sh in shapes])
        _, margin = roll_ladder(robot, poses(P.reshape(-1, 3), R0))
        ok = (margin.max(axis=(1, 2)) >= 0.0).reshape(P.shape[0], probe.size).all(axis=1)
        for c in np.flatnonzero(ok):
            i, y = idx[c // len(yaws)], c % len(yaws)
            Tc = poses(T[i, :3, 3] + shapes[y], R0)
            m, _, rolls = free_roll_margin(robot, Tc, densify)
            if m >= 0.0:
                found.append((m, len(found), Tc, y, rolls))
                if len(found) == candidates:
                    break
        if len(found) == candidates:
            break
    if not found:
        raise RuntimeError("no free-roll placement found")
    m, _, Tc, y, rolls = max(found, key=lambda f: (f[0], -f[1]))
    Tc = poses(Tc[:, :3, 3], R0 @ rot_z(float(rolls[0])))
    info = {"centre": (Tc[0, :3, 3] - shapes[y][0]).round(4).tolist(),
            "yaw_deg": round(float(np.rad2deg(yaws[y])), 1),
            "roll_deg_range": [round(float(np.rad2deg(v)), 1)
                               for v in (np.unwrap(rolls).min(),
                                         np.unwrap(rolls).max())]}  # fmt: skip
    return Tc, m, info


def make_square_tool_up(robot: Robot) -> tuple[dict, float, dict]:
    """The paper's square (0.2 m, 100 points) with the tool straight up, the roll free."""
    T, m, info = square_tool_up_search(robot)
    tol = {"about_tool_z": np.pi}
    return request(T, densify=False, orientation_tolerance=tol), m, info


def bead_points(length: float = 0.2, width: float = 0.12) -> np.ndarray:
    """A closed rectangular bead (6, 3) [m], centred at 0, from and to the middle of a long side.

    Starting mid-side leaves all four corners inner waypoints, so that each can be blended.
    """
    a, b = length / 2, width / 2
    return np.array([[0.0, -b, 0.0], [a, -b, 0.0], [a, b, 0.0], [-a, b, 0.0], [-a, -b, 0.0],
                     [0.0, -b, 0.0]])  # fmt: skip


#: The sealant bead's process: tool speed on every segment [m/s], corner blend radius [m].
BEAD_SPEED = 0.05
BEAD_BLEND = 0.005


def make_sealant_bead(robot: Robot) -> tuple[dict, float, dict]:
    """A sealant bead around a rectangle at 50 mm/s, 5 mm blends, the nozzle down, roll free."""
    T, m, info = free_roll_search(robot, bead_points(), np.array([0.0, 0.0, -1.0]),
                                  densify=True, yaws=(0.0, np.pi / 2))  # fmt: skip
    req = request(T, densify=True, blend_radius=BEAD_BLEND,
                  orientation_tolerance={"about_tool_z": np.pi})  # fmt: skip
    for w in req["waypoints"][:-1]:
        w["speed"] = BEAD_SPEED
    return req, m, info


#: Each example file by name, and the function that makes its request.
MAKERS = {"square": make_square, "circle": make_circle, "helix": make_helix,
          "near_singular": make_near_singular, "square_tool_up": make_square_tool_up,
          "sealant_bead": make_sealant_bead}  # fmt: skip


if __name__ == "__main__":
    main()
