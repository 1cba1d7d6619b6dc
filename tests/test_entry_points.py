"""The commands the README names, run as a person runs them: subprocesses of this interpreter.

``python -m hiika`` (``make demo``), ``python -m planner plan`` and the installed
``hiika-planner`` script, ``examples/make_examples.py`` (the examples regenerate byte for byte)
and ``python -m api.examples_bundle`` (the shipped bundle too). Each is judged by what it
writes: the demo's errors against the promised bounds, the trajectory file's first and last
samples, its waypoints and its plot.
"""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np

import hiika
from api.examples import BUNDLE, SOURCE_DIR

ROOT = Path(__file__).resolve().parents[1]
#: The bounds every exact solution meets (README): 1e-10 m and 1e-9 rad, by FK.
POSITION_BOUND, ORIENTATION_BOUND = 1e-10, 1e-9
#: Table 5's first HIIKA row of each pose, as the demo prints a joint vector (4 decimals).
TABLE5 = {"pose-1": "1.0466 1.5448 1.6129 1.0472 -1.0909 -1.5502",
          "pose-2": "1.0460 1.5324 1.6331 1.0472 -1.1119 -1.5402"}  # fmt: skip


def run(*args: str | Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run a command in the repository's root; its output as text."""
    return subprocess.run([str(a) for a in args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)  # fmt: skip


def test_the_demo_solves_the_papers_poses_within_the_promised_bounds() -> None:
    proc = run(sys.executable, "-m", "hiika", "--repeat", "1")
    assert proc.returncode == 0, proc.stderr
    rows = re.findall(r"^(pose-1|pose-2|initial)\s+(hiika|analytic|paper)\s+(\d+)\s+(\d+)"
                      r"\s+(\S+)\s+(\S+)\s+(\S+)$", proc.stdout, re.M)  # fmt: skip
    assert [(r[0], r[1]) for r in rows] == [
        (pose, method) for pose in ("pose-1", "pose-2", "initial")
        for method in ("hiika", "analytic", "paper")
    ], proc.stdout  # fmt: skip
    for pose, method, n, n_lim, pos_err, ori_err_deg, _ in rows:
        pos, ori = float(pos_err), np.deg2rad(float(ori_err_deg))
        if method == "paper":
            # Algorithm 1 is approximate: within its gamma = 1 deg and a few mm, not exact.
            assert int(n) >= 1 and ori <= np.deg2rad(1.0) and pos < 1e-2, (pose, method)
        else:
            assert int(n) == 8, (pose, method)
            assert pos <= POSITION_BOUND and ori <= ORIENTATION_BOUND, (pose, method)
        assert 0 <= int(n_lim) <= int(n)
    # The table is followed by every slot's joint vector: Table 5's vector is among them.
    blocks = dict(re.findall(r"^(pose-1|pose-2|initial)\s+hiika\s.*?\n((?:.*\n)*?)\n",
                             proc.stdout, re.M))  # fmt: skip
    for pose, vector in TABLE5.items():
        vectors = [" ".join(m.split()) for m in re.findall(r"\[([^\]]*)\]", blocks[pose])]
        assert vector in vectors, (pose, vectors)
    initial = blocks["initial"]
    assert initial.count("within limits") >= 1


def _check_trajectory(doc: dict, request: dict) -> None:
    """A trajectory document (columns layout) that starts and ends at rest on its waypoints."""
    t = np.array(doc["time_from_start"])
    q, qd, qdd = (np.array(doc[k]) for k in ("positions", "velocities", "accelerations"))
    assert t[0] == 0.0 and np.all(np.diff(t) > 0) and q.shape == qd.shape == (t.size, 6)
    for arr in (qd, qdd):
        assert np.abs(arr[0]).max() <= 1e-9 and np.abs(arr[-1]).max() <= 1e-9
    assert len(doc["waypoint_times"]) == len(request["waypoints"])
    assert doc["waypoint_times"][-1] == t[-1]
    # It ends on the last waypoint: the FK of the last sample is that pose.
    robot = hiika.load_robot(request["robot"])
    T = hiika.forward_kinematics(robot, q[-1])
    p = request["waypoints"][-1]["position"]
    np.testing.assert_allclose(T[:3, 3], [p["x"], p["y"], p["z"]], atol=1e-6)


def test_python_m_planner_writes_the_trajectory_and_the_plot(tmp_path: Path) -> None:
    out, png = tmp_path / "out.json", tmp_path / "out.png"
    src = ROOT / "examples" / "square.json"
    proc = run(sys.executable, "-m", "planner", "plan", src, "-o", out, "--plot", png)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("square.json: 100 waypoints,")
    assert f"wrote {out}" in proc.stdout and f"wrote {png}" in proc.stdout
    doc = json.loads(out.read_text())
    request = json.loads(src.read_text())
    _check_trajectory(doc, request)
    assert re.search(rf"duration {doc['diagnostics']['duration']:.3f} s", proc.stdout)
    # A PNG of the four panels: 9 x 10 inches at 110 dpi.
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    assert struct.unpack(">II", data[16:24]) == (990, 1100)


def test_the_installed_hiika_planner_script_plans_and_reports_bad_input(tmp_path: Path) -> None:
    # pip puts [project.scripts] beside the interpreter (make install: .venv/bin).
    script = Path(sys.executable).parent / "hiika-planner"
    assert script.is_file(), f"{script} missing: the package is not installed (make install)"
    out = tmp_path / "points.json"
    src = ROOT / "examples" / "near_singular.json"
    proc = run(script, "plan", src, "-o", out, "--layout", "points")
    assert proc.returncode == 0, proc.stderr
    assert "warning:" in proc.stdout and "singular" in proc.stdout  # it passes near one
    doc = json.loads(out.read_text())
    points = doc["points"]
    columns = {"time_from_start": [p["time_from_start"] for p in points],
               **{k: [p[k] for p in points] for k in ("positions", "velocities",
                                                      "accelerations")}}  # fmt: skip
    _check_trajectory({**doc, **columns}, json.loads(src.read_text()))
    missing = run(script, "plan", tmp_path / "missing.json")
    assert missing.returncode == 2 and "cannot read" in missing.stderr
    empty = tmp_path / "empty.json"
    empty.write_text(json.dumps({"robot": "paper-arm", "waypoints": []}))
    refused = run(script, "plan", empty)
    assert refused.returncode == 2 and "waypoints" in refused.stderr


def test_make_examples_regenerates_the_example_files_byte_for_byte(tmp_path: Path) -> None:
    # Two processes (the square alone takes about half of the time) on the two cores.
    script = ROOT / "examples" / "make_examples.py"
    groups = [["square", "sealant_bead"], ["circle", "helix", "near_singular", "square_tool_up"]]
    procs = [subprocess.Popen([sys.executable, str(script), "--out", str(tmp_path), *names],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)  # fmt: skip
             for names in groups]  # fmt: skip
    for proc in procs:
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr
    shipped = sorted(p.name for p in SOURCE_DIR.glob("*.json"))
    assert sorted(p.name for p in tmp_path.glob("*.json")) == shipped
    stale = [name for name in shipped
             if (tmp_path / name).read_bytes() != (SOURCE_DIR / name).read_bytes()]  # fmt: skip
    assert not stale, f"examples/ is not what make_examples.py writes: {stale} (make examples)"


def test_examples_bundle_writes_the_shipped_bundle_byte_for_byte(tmp_path: Path) -> None:
    out = tmp_path / "examples.json"
    proc = run(sys.executable, "-m", "api.examples_bundle", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert f"wrote 6 examples to {out}" in proc.stderr
    assert out.read_bytes() == BUNDLE.read_bytes(), (
        "api/static/examples.json is stale: run `make examples-bundle`"
    )
