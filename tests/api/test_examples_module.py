"""api/examples.py: its example poses pinned by an independent FK, and its shipped bundle strict.

``POSE_A`` and ``POSE_B`` are printed with 6 decimals. They are checked here against a forward
kinematics written from the preset's data file alone (``hiika/robots/paper-arm.toml``, read with
``tomllib``; eq. (1) of the paper, modified DH, link by link, then the flange row), with the
quaternion from scipy's ``Rotation``: no code of hiika computes the reference. That chain is
itself pinned to the paper by the initial configuration of Fig. 7. hiika's own FK against the
paper (Appendix A, Table 1, Fig. 7) is tests/hiika/test_fk.py and test_robot.py.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import hiika
from api import examples as ex

PRESET = Path(hiika.__file__).resolve().parent / "robots" / "paper-arm.toml"
#: Half a unit of the 6th decimal, the precision the poses are printed with (and float slack).
HALF_ULP_6 = 0.5e-6 + 1e-12


def rot_x(a: float) -> np.ndarray:
    """Homogeneous rotation about x, (4, 4)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a: float) -> np.ndarray:
    """Homogeneous rotation about z, (4, 4)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float, y: float, z: float) -> np.ndarray:
    """Homogeneous translation, (4, 4) [m]."""
    T = np.eye(4)
    T[:3, 3] = x, y, z
    return T


def independent_fk(q: list[float]) -> np.ndarray:
    """Tool pose (4, 4) [m] of paper-arm at q (6,) [rad], from the data file alone.

    ``T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)``,
    ``theta_i = q_i + theta_offset_i``, then the fixed flange row the same way.
    """
    doc = tomllib.loads(PRESET.read_text())
    # This arm has no base, tool or other frames: the chain is the DH rows and the flange.
    assert set(doc) == {"name", "description", "joint_names", "dh", "flange", "limits", "home"}
    dh, fl = doc["dh"], doc["flange"]
    T = np.eye(4)
    for i in range(6):
        theta = q[i] + np.deg2rad(dh["theta_offset_deg"][i])
        T = (T @ rot_x(np.deg2rad(dh["alpha_deg"][i])) @ trans(dh["a"][i], 0, 0)
             @ rot_z(theta) @ trans(0, 0, dh["d"][i]))  # fmt: skip
    return (T @ rot_x(np.deg2rad(fl["alpha_deg"])) @ trans(fl["a"], 0, 0)
            @ rot_z(np.deg2rad(fl["theta_deg"])) @ trans(0, 0, fl["d"]))  # fmt: skip


def pose_values(T: np.ndarray) -> dict[str, dict[str, float]]:
    """Position and unit quaternion (w >= 0) of T in the request layout, unrounded."""
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()  # scipy: scalar last
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    p = T[:3, 3]
    return {"position": {"x": p[0], "y": p[1], "z": p[2]},
            "orientation": {"w": w, "x": x, "y": y, "z": z}}  # fmt: skip


def test_the_independent_chain_gives_the_papers_initial_pose() -> None:
    # Fig. 7 / the reference data: at (90, 90, 90, 0, -90, -90) deg the tool point is at
    # (0, -0.6794, 0) in the DH base frame, d3 + d5 + a6 along -y.
    T = independent_fk(list(np.deg2rad([90, 90, 90, 0, -90, -90])))
    np.testing.assert_allclose(T[:3, 3], [0.0, -0.6794, 0.0], atol=1e-12)


#: (joint vector as shipped, the degrees it rounds, the pose shipped as its FK).
CASES = [
    pytest.param(ex.Q_A, [60, 120, 90, 30, -60, -90], ex.POSE_A, id="A"),
    pytest.param(ex.Q_B, [75, 115, 95, 35, -55, -95], ex.POSE_B, id="B"),
]


@pytest.mark.parametrize(("q", "degrees", "pose"), CASES)
def test_joint_vectors_are_the_stated_degrees_to_6_decimals(
    q: list[float], degrees: list[int], pose: dict
) -> None:
    assert q == [round(float(v), 6) for v in np.deg2rad(degrees)]


@pytest.mark.parametrize(("q", "degrees", "pose"), CASES)
def test_poses_are_the_fk_of_the_stated_degrees_to_their_6_decimals(
    q: list[float], degrees: list[int], pose: dict
) -> None:
    # The FK of the exact degrees, as the module says (Q_A itself is rounded: its FK differs
    # from the exact one by up to 4e-7, and POSE_A.orientation.w would be off by 1 in the 6th).
    exact = pose_values(independent_fk(list(np.deg2rad(degrees))))
    assert pose.keys() == exact.keys()
    for part, values in exact.items():
        assert pose[part].keys() == values.keys()
        for key, v in values.items():
            printed = pose[part][key]
            assert printed == round(printed, 6), f"{part}.{key} has more than 6 decimals"
            assert abs(printed - v) <= HALF_ULP_6, f"{part}.{key}: printed {printed}, FK {v!r}"
    # The shipped joint vector is within the same rounding of the shipped pose.
    rounded = pose_values(independent_fk(q))
    for part, values in rounded.items():
        for key, v in values.items():
            assert abs(pose[part][key] - v) <= 2e-6, (part, key)


@pytest.mark.parametrize(("q", "degrees", "pose"), CASES)
def test_joint_vectors_are_in_limit_non_singular_solutions_of_their_poses(
    q: list[float], degrees: list[int], pose: dict
) -> None:
    """What the module's docstring says of them, and why the start of TWO_POINTS plans."""
    robot = hiika.load_robot("paper-arm")
    p, o = pose["position"], pose["orientation"]
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([o["x"], o["y"], o["z"], o["w"]]).as_matrix()
    T[:3, 3] = p["x"], p["y"], p["z"]
    res = hiika.solve_ik(robot, T)
    near = np.max(np.abs(res.q - np.array(q)), axis=1)
    slot = int(np.nanargmin(near))
    # The pose is rounded to 1e-6, so its solution is within a few 1e-6 rad of q.
    assert near[slot] < 1e-4
    assert res.within_limits[slot] and res.singular[slot] == 0
    assert np.all(np.array(q) > robot.q_min) and np.all(np.array(q) < robot.q_max)


def test_two_points_starts_at_q_a_and_goes_to_pose_b() -> None:
    assert ex.TWO_POINTS["start"] == {"positions": ex.Q_A}
    assert ex.TWO_POINTS["waypoints"] == [ex.POSE_A, ex.POSE_B]


# The shipped bundle: present, readable and holding the square, or an error naming the file.


@pytest.fixture()
def bundle_at(monkeypatch: pytest.MonkeyPatch) -> Iterator[object]:
    """Point the module at another bundle file (a callable taking the path); caches cleared."""

    def point(path: Path) -> None:
        monkeypatch.setattr(ex, "BUNDLE", path)
        ex.examples.cache_clear()

    yield point
    ex.examples.cache_clear()


def test_the_shipped_bundle_is_read_and_has_the_square() -> None:
    names = set(ex.examples())
    assert {"square", "circle", "helix", "near_singular"} <= names
    square = ex.square()
    assert square == json.loads((ex.SOURCE_DIR / "square.json").read_text())
    assert len(square["waypoints"]) == 100
    assert ex.plan_examples()["square"]["value"] == square
    assert ex.example("no-such-example") is None


@pytest.mark.parametrize(("content", "reason"), [
    (None, "cannot be read"),
    ("{not json", "cannot be read"),
    ("[]", "not a non-empty JSON object"),
    ("{}", "not a non-empty JSON object"),
    ('{"square": {"summary": "s"}}', "entry 'square'"),
    ('{"square": {"summary": 1, "request": {}}}', "entry 'square'"),
])  # fmt: skip
def test_a_broken_bundle_is_an_error_naming_the_file(
    tmp_path: Path, bundle_at: object, content: str | None, reason: str
) -> None:
    path = tmp_path / "examples.json"
    if content is not None:
        path.write_text(content)
    bundle_at(path)  # type: ignore[operator]
    for call in (ex.examples, ex.square, lambda: ex.example("circle"), ex.plan_examples):
        with pytest.raises(ex.BundleError) as info:
            call()
        assert info.value.path == path and str(path) in str(info.value)
        assert reason in info.value.reason


def test_a_bundle_without_the_square_is_an_error(tmp_path: Path, bundle_at: object) -> None:
    path = tmp_path / "examples.json"
    path.write_text(json.dumps({"circle": {"summary": "c", "request": {"waypoints": []}}}))
    bundle_at(path)  # type: ignore[operator]
    assert ex.example("circle") == {"waypoints": []}
    with pytest.raises(ex.BundleError, match="has no 'square' example .it has: circle."):
        ex.square()
