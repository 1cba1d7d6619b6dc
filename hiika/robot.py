"""The arm model: a modified-DH table, fixed frames, limits, and the geometry HIIKA relies on.

Frames chain like dominoes:
``T_world_tool = T_world_base @ T_base_6(q) @ T_6_flange @ T_flange_tool``.
``T_base_6(q)`` is the product of the six modified (Craig) DH transforms of eq. (1) of the paper,
``T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)`` with
``theta_i = q_i + theta_offset_i``. All lengths in metres, all angles in radians.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InvalidRobot, UnknownRobot

FloatArray = NDArray[np.float64]

#: Two axes meet when their common normal is shorter than this fraction of the arm's size.
_MEET_RTOL = 1e-9


def _frozen(a: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    arr = np.array(a, dtype=np.float64)
    if arr.shape != shape:
        raise InvalidRobot(name, f"expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidRobot(name, "values must be finite")
    arr.setflags(write=False)
    return arr


def dh_transform(a: float, alpha: float, d: float, theta: float) -> FloatArray:
    """Return the modified-DH link transform of eq. (1), shape (4, 4)."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


#: Largest magnitudes accepted per field (translations of the transforms: their last column).
_BOUNDS = (
    ("dh_a", 1e3, "m"), ("dh_d", 1e3, "m"), ("dh_alpha", 1e3, "rad"),
    ("dh_theta_offset", 1e3, "rad"), ("T_6_flange", 1e3, "m"), ("T_world_base", 1e3, "m"),
    ("T_flange_tool", 1e3, "m"), ("q_min", 1e3, "rad"), ("q_max", 1e3, "rad"),
    ("v_max", 1e6, "rad/s"), ("a_max", 1e9, "rad/s^2"), ("j_max", 1e12, "rad/s^3"),
)


def _is_rigid(T: FloatArray, tol: float = 1e-9) -> bool:
    R = T[:3, :3]
    with np.errstate(over="ignore", invalid="ignore"):  # huge entries: inf or NaN, not rigid
        return bool(
            np.allclose(R.T @ R, np.eye(3), atol=tol)
            and abs(np.linalg.det(R) - 1.0) < tol
            and np.allclose(T[3], [0, 0, 0, 1], atol=tol)
        )


@dataclass(frozen=True)
class Geometry:
    """Points and axes of the arm at q = 0, in the DH base frame (frame 0).

    Attributes:
        axis_points: A point on each joint axis, shape (6, 3) [m].
        axis_dirs: Unit direction of each joint axis, shape (6, 3).
        shoulder: O, where axes 1, 2, 3 meet, shape (3,) [m].
        elbow: E at q = 0, where axes 3, 4, 5 meet, shape (3,) [m].
        wrist: W at q = 0, where axes 5 and 6 meet, shape (3,) [m].
        d3: |E - O| [m].
        d5: |W - E| [m].
        c56: (E - W) . z6, a constant of the arm [m] (0 when axes 5 and 6 are perpendicular).
        wrist_in_6: W in frame 6, shape (3,) [m].
        z6_in_6: axis 6 in frame 6, shape (3,).
        T_0_6_zero: frame 6 at q = 0 in frame 0, shape (4, 4).
    """

    axis_points: FloatArray
    axis_dirs: FloatArray
    shoulder: FloatArray
    elbow: FloatArray
    wrist: FloatArray
    d3: float
    d5: float
    c56: float
    wrist_in_6: FloatArray
    z6_in_6: FloatArray
    T_0_6_zero: FloatArray


def _closest_points(
    p1: FloatArray, u1: FloatArray, p2: FloatArray, u2: FloatArray
) -> tuple[FloatArray, FloatArray, float] | None:
    """Closest points of two lines and their distance; None if the lines are parallel."""
    w = p1 - p2
    b = float(u1 @ u2)
    den = 1.0 - b * b
    if den < 1e-12:
        return None
    d, e = float(u1 @ w), float(u2 @ w)
    s = (b * e - d) / den
    t = (e - b * d) / den
    c1, c2 = p1 + s * u1, p2 + t * u2
    return c1, c2, float(np.linalg.norm(c1 - c2))


def _analyse(dh_a: FloatArray, dh_alpha: FloatArray, dh_d: FloatArray, off: FloatArray) -> Geometry:
    """Check the family conditions and extract the geometry HIIKA needs.

    Raises:
        InvalidRobot: naming the condition that fails.
    """
    frames = []
    T = np.eye(4)
    for i in range(6):
        T = T @ dh_transform(dh_a[i], dh_alpha[i], dh_d[i], off[i])
        frames.append(T.copy())
    pts = np.array([F[:3, 3] for F in frames])
    dirs = np.array([F[:3, 2] for F in frames])
    scale = max(1.0, float(np.abs(dh_a).sum() + np.abs(dh_d).sum()))
    tol = _MEET_RTOL * scale

    def meet(i: int, j: int, what: str) -> FloatArray:
        r = _closest_points(pts[i], dirs[i], pts[j], dirs[j])
        if r is None:
            raise InvalidRobot("dh", f"{what}: axes {i + 1} and {j + 1} are parallel")
        c1, c2, dist = r
        if dist > tol:
            raise InvalidRobot(
                "dh", f"{what}: axes {i + 1} and {j + 1} miss each other by {dist:.3g} m"
            )
        return 0.5 * (c1 + c2)

    o12, o23 = meet(0, 1, "spherical shoulder"), meet(1, 2, "spherical shoulder")
    if np.linalg.norm(o12 - o23) > tol:
        raise InvalidRobot("dh", "spherical shoulder: axes 1, 2 and 3 do not meet in one point")
    e34, e45 = meet(2, 3, "elbow"), meet(3, 4, "elbow")
    if np.linalg.norm(e34 - e45) > tol:
        raise InvalidRobot("dh", "elbow: axes 3, 4 and 5 do not meet in one point")
    w56 = meet(4, 5, "wrist")
    O, E, W = o12, e34, w56
    d3, d5 = float(np.linalg.norm(E - O)), float(np.linalg.norm(W - E))
    if d3 <= tol:
        raise InvalidRobot("dh", "link length d3 = |E - O| must be > 0")
    if d5 <= tol:
        raise InvalidRobot("dh", "link length d5 = |W - E| must be > 0")
    T06 = frames[5]
    R06 = T06[:3, :3]
    return Geometry(
        axis_points=pts,
        axis_dirs=dirs,
        shoulder=O,
        elbow=E,
        wrist=W,
        d3=d3,
        d5=d5,
        c56=float((E - W) @ dirs[5]),
        wrist_in_6=R06.T @ (W - T06[:3, 3]),
        z6_in_6=R06.T @ dirs[5],
        T_0_6_zero=T06,
    )


@dataclass(frozen=True)
class Robot:
    """A 6-DOF arm of the HIIKA family; all arrays float64 and read-only.

    Attributes:
        name: Preset or user-given name.
        dh_a, dh_alpha, dh_d, dh_theta_offset: Modified DH columns a_{i-1} [m], alpha_{i-1} [rad],
            d_i [m], theta offset [rad], each shape (6,).
        T_6_flange: Fixed transform from frame 6 to the flange (the paper's T67), shape (4, 4).
        T_world_base: Base of the arm in the world (request) frame, shape (4, 4).
        T_flange_tool: Tool centre point on the flange, shape (4, 4).
        q_min, q_max: Joint position limits, shape (6,) [rad]; a range may exceed 2*pi.
        v_max, a_max, j_max: Velocity, acceleration, jerk limits, shape (6,) [rad/s, /s^2, /s^3].
        joint_names: Six names.
        home: A configuration to show and start from, shape (6,) [rad].
    """

    name: str
    dh_a: FloatArray
    dh_alpha: FloatArray
    dh_d: FloatArray
    dh_theta_offset: FloatArray
    T_6_flange: FloatArray
    q_min: FloatArray
    q_max: FloatArray
    v_max: FloatArray
    a_max: FloatArray
    j_max: FloatArray
    T_world_base: FloatArray = field(default_factory=lambda: _frozen(np.eye(4), (4, 4), "base"))
    T_flange_tool: FloatArray = field(default_factory=lambda: _frozen(np.eye(4), (4, 4), "tool"))
    joint_names: tuple[str, ...] = tuple(f"joint_{i}" for i in range(1, 7))
    home: FloatArray | None = None
    description: str = ""
    geometry: Geometry = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Validate every field and derive the geometry (raises :class:`InvalidRobot`)."""
        fix = {
            "dh_a": (6,), "dh_alpha": (6,), "dh_d": (6,), "dh_theta_offset": (6,),
            "T_6_flange": (4, 4), "T_world_base": (4, 4), "T_flange_tool": (4, 4),
            "q_min": (6,), "q_max": (6,), "v_max": (6,), "a_max": (6,), "j_max": (6,),
        }  # fmt: skip
        for key, shape in fix.items():
            object.__setattr__(self, key, _frozen(getattr(self, key), shape, key))
        # Magnitudes of an arm in SI units: beyond these the geometry overflows in float64
        # (and no arm is kilometres long or turns through thousands of radians).
        for key, bound, unit in _BOUNDS:
            arr = getattr(self, key)
            if arr.shape == (4, 4):
                arr = arr[:3, 3]
            bad = np.nonzero(np.abs(arr) > bound)[0]
            if bad.size:
                raise InvalidRobot(key, f"entry {int(bad[0]) + 1} is {float(arr[bad[0]]):g}: "
                                        f"at most {bound:g} {unit} in magnitude")
        for key in ("T_6_flange", "T_world_base", "T_flange_tool"):
            if not _is_rigid(getattr(self, key)):
                raise InvalidRobot(key, "not a rigid transform (orthonormal rotation, det +1)")
        bad = np.nonzero(self.q_min >= self.q_max)[0]
        if bad.size:
            j = int(bad[0])
            raise InvalidRobot("q_min", f"joint {j + 1}: lower limit must be below the upper one")
        for key in ("v_max", "a_max", "j_max"):
            bad = np.nonzero(getattr(self, key) <= 0)[0]
            if bad.size:
                raise InvalidRobot(key, f"joint {int(bad[0]) + 1}: limit must be > 0")
        if len(self.joint_names) != 6:
            raise InvalidRobot("joint_names", "exactly 6 names are needed")
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        home = np.clip(np.zeros(6), self.q_min, self.q_max) if self.home is None else self.home
        object.__setattr__(self, "home", _frozen(home, (6,), "home"))
        geo = _analyse(self.dh_a, self.dh_alpha, self.dh_d, self.dh_theta_offset)
        object.__setattr__(self, "geometry", geo)

    @functools.cached_property
    def constants(self) -> NDArray[np.void]:
        """The solvers' constants of this arm as one read-only record (see hiika.constants).

        Built on first use and kept: the arm is frozen, so they never change.
        """
        from .constants import arm_constants  # the solvers' module, which imports this one

        return arm_constants(self)

    @property
    def T_6_tool(self) -> FloatArray:
        """Frame 6 to the tool centre point, shape (4, 4)."""
        return self.T_6_flange @ self.T_flange_tool

    def within_limits(self, qs: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether each joint vector lies within the position limits, shape (...,)."""
        q = np.asarray(qs, dtype=np.float64)
        return np.all((q >= self.q_min - tol) & (q <= self.q_max + tol), axis=-1)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (SI units)."""
        return {
            "name": self.name,
            "description": self.description,
            "joint_names": list(self.joint_names),
            "dh": {
                "convention": "modified (Craig)",
                "a": self.dh_a.tolist(),
                "alpha": self.dh_alpha.tolist(),
                "d": self.dh_d.tolist(),
                "theta_offset": self.dh_theta_offset.tolist(),
            },
            "T_6_flange": self.T_6_flange.tolist(),
            "T_world_base": self.T_world_base.tolist(),
            "T_flange_tool": self.T_flange_tool.tolist(),
            "limits": {
                "position": np.stack([self.q_min, self.q_max], axis=1).tolist(),
                "velocity": self.v_max.tolist(),
                "acceleration": self.a_max.tolist(),
                "jerk": self.j_max.tolist(),
            },
            "home": self.home.tolist() if self.home is not None else None,
        }


def _deg_or_rad(table: dict[str, Any], key: str) -> Any:
    if key in table:
        return np.asarray(table[key], dtype=np.float64)
    if f"{key}_deg" in table:
        return np.deg2rad(np.asarray(table[f"{key}_deg"], dtype=np.float64))
    raise InvalidRobot(key, "missing")


def robot_from_dict(data: dict[str, Any]) -> Robot:
    """Build a :class:`Robot` from the preset layout (see ``hiika/robots/paper-arm.toml``).

    Raises:
        InvalidRobot: if a field is missing or malformed, or the arm is outside the family.
    """
    try:
        dh, fl, lim = data["dh"], data["flange"], data["limits"]
        T6f = dh_transform(
            float(fl.get("a", 0.0)),
            float(_deg_or_rad(fl, "alpha")),
            float(fl.get("d", 0.0)),
            float(_deg_or_rad(fl, "theta")),
        )
        pos = _deg_or_rad(lim, "position")
        home = data.get("home")
        return Robot(
            name=str(data.get("name", "custom")),
            description=str(data.get("description", "")),
            joint_names=tuple(data.get("joint_names", [f"joint_{i}" for i in range(1, 7)])),
            dh_a=np.asarray(dh["a"], dtype=np.float64),
            dh_alpha=_deg_or_rad(dh, "alpha"),
            dh_d=np.asarray(dh["d"], dtype=np.float64),
            dh_theta_offset=(
                _deg_or_rad(dh, "theta_offset")
                if ("theta_offset" in dh or "theta_offset_deg" in dh)
                else np.zeros(6)
            ),
            T_6_flange=T6f,
            T_world_base=np.asarray(data.get("T_world_base", np.eye(4)), dtype=np.float64),
            T_flange_tool=np.asarray(data.get("T_flange_tool", np.eye(4)), dtype=np.float64),
            q_min=pos[:, 0],
            q_max=pos[:, 1],
            v_max=np.asarray(lim["velocity"], dtype=np.float64),
            a_max=np.asarray(lim["acceleration"], dtype=np.float64),
            j_max=np.asarray(lim["jerk"], dtype=np.float64),
            home=None if home is None else _deg_or_rad(home, "q"),
        )
    except KeyError as err:
        raise InvalidRobot(str(err.args[0]), "missing") from err
    except (TypeError, IndexError) as err:
        raise InvalidRobot("robot", f"malformed description: {err}") from err


def robot_names() -> list[str]:
    """Names of the presets shipped in ``hiika/robots``."""
    files = resources.files("hiika") / "robots"
    return sorted(p.name[: -len(".toml")] for p in files.iterdir() if p.name.endswith(".toml"))


def load_robot(name: str = "paper-arm") -> Robot:
    """Load a preset arm by name.

    Raises:
        UnknownRobot: listing the known names.
    """
    known = robot_names()
    if name not in known:
        raise UnknownRobot(name, known)
    text = (resources.files("hiika") / "robots" / f"{name}.toml").read_text()
    return robot_from_dict(tomllib.loads(text))
