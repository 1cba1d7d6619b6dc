"""The web page in a real browser: Playwright driving Debian's Chromium against the real server.

Every request that does not go to the loopback server is aborted and recorded, so the page is
shown to work with no internet (plotly.js comes from the service); every script error and every
error on the browser console fails the test. Skipped, with the reason in pytest's summary (-ra),
when Chromium or Playwright is missing: ``apt-get install chromium``.

The process-path parts of the page (issue 11: tool speed, blends, rotation about tool z) are
checked twice: on a real plan of a request with blends, segment speeds and a free rotation, and on
responses the test writes itself (the fields present with known values, absent, empty or null),
answered to the page in place of the service's, so that the page's reading of every field is
pinned whatever the planner chooses.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
import numpy as np
import pytest
from live_server import LiveServer, live_server

from api.examples import square
from hiika import forward_kinematics, load_robot

pytestmark = [pytest.mark.system, pytest.mark.browser]

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
if not Path(CHROMIUM).is_file():
    pytest.skip(
        f"browser test skipped: Debian's Chromium is not installed ({CHROMIUM} missing; "
        "apt-get install chromium)",
        allow_module_level=True,
    )
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="browser test skipped: playwright is not installed"
)

#: Flags for a headless Chromium in a container with no network (see the service notes).
CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]  # fmt: skip
LOOPBACK = {"127.0.0.1", "localhost", "::1", "[::1]"}
TIME_PLOTS = ["plot-positions", "plot-velocities", "plot-accelerations", "plot-jerks"]
PROCESS_PLOTS = ["plot-tool-speed", "plot-rotation"]
#: The response fields of issue 11 (top level, then in ``diagnostics``).
PROCESS_FIELDS = ("tool_speed", "waypoint_rotations", "blend_deviations")
PROCESS_DIAGNOSTICS = ("segment_speeds", "blends", "tool_limits")
TIMEOUT_MS = 30_000


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """The real server with 2 workers."""
    with live_server(tmp_path_factory.mktemp("viewer") / "server.log", HIIKA_WORKERS="2") as s:
        yield s


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Debian's Chromium, headless, driven by Playwright (no browser download)."""
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


class Page:
    """A page of the viewer with every non-loopback request aborted and recorded."""

    def __init__(self, browser: Any, base: str) -> None:
        """Open a fresh context and go to the viewer."""
        self.context = browser.new_context(accept_downloads=True)
        self.page = self.context.new_page()
        self.page.set_default_timeout(TIMEOUT_MS)
        self.blocked: list[str] = []
        self.errors: list[str] = []
        #: Console errors a test expects (substrings), e.g. the browser's line for a 422 answer.
        self.expected_console: list[str] = []
        self.page.on("pageerror", lambda exc: self.errors.append(str(exc)))
        self.page.on("console", self._console)
        self.page.route("**/*", self._guard)
        self.page.goto(f"{base}/")
        self.page.wait_for_selector("body[data-ready=true]")

    def _console(self, msg: Any) -> None:
        if msg.type == "error" and not any(s in msg.text for s in self.expected_console):
            self.errors.append(f"console: {msg.text}")

    def answer_plans_with(self, body: dict[str, Any]) -> None:
        """Answer every ``POST /v1/plan`` with ``body`` instead of the service's answer."""
        text = json.dumps(body)
        self.page.route(
            "**/v1/plan",
            lambda route: route.fulfill(status=200, content_type="application/json", body=text),
        )

    def _guard(self, route: Any) -> None:
        if urlsplit(route.request.url).hostname in LOOPBACK:
            route.continue_()
        else:
            self.blocked.append(route.request.url)
            route.abort()

    def plan(self, request: dict[str, Any] | None = None, *, expect: str = "done") -> None:
        """Plan the request in the text box (or ``request``) and wait for the outcome."""
        if request is not None:
            self.page.fill("#request", json.dumps(request))
        self.page.click("#plan")
        self.page.wait_for_selector(f"#status[data-state={expect}]")

    def traces(self, plot_id: str) -> list[dict[str, Any]]:
        """Name, dash style and number of points of each trace plotly drew in ``plot_id``."""
        return self.page.evaluate(
            """id => (document.getElementById(id).data || []).map(t => ({
                   name: t.name, dash: (t.line && t.line.dash) || "solid",
                   n: t.x.length, type: t.type}))""",
            plot_id,
        )

    def trace_data(self, plot_id: str, name: str) -> dict[str, list[Any]]:
        """The x and y values (None between pieces) of the trace called ``name`` in ``plot_id``."""
        return self.page.evaluate(
            """([id, name]) => {
                   const t = (document.getElementById(id).data || []).find(d => d.name === name);
                   return t ? {x: Array.from(t.x), y: Array.from(t.y)} : null; }""",
            [plot_id, name],
        )

    def table(self, selector: str) -> list[list[str]]:
        """The cell texts of each body row of the table at ``selector``."""
        return self.page.eval_on_selector_all(
            f"{selector} tbody tr",
            "rows => rows.map(r => Array.from(r.cells).map(c => c.textContent))",
        )

    def close(self) -> None:
        """Close the page's context."""
        self.context.close()


@pytest.fixture()
def page(browser: Any, server: LiveServer) -> Iterator[Page]:
    """A fresh viewer page; fails the test if it tried to reach outside or raised an error."""
    p = Page(browser, server.base)
    try:
        yield p
        assert p.blocked == [], f"the page tried to reach outside: {p.blocked}"
        assert p.errors == [], f"script errors: {p.errors}"
    finally:
        p.close()


def test_the_page_loads_offline_with_plotly_from_the_service(
    page: Page, server: LiveServer
) -> None:
    names = page.page.eval_on_selector_all("#example option", "els => els.map(e => e.value)")
    assert {"square", "circle", "helix"} <= set(names)
    assert page.page.input_value("#example") == "square"
    assert page.page.evaluate("typeof window.Plotly") == "object"
    # The square is loaded into the text box, as GET /v1/examples/square answers it.
    assert json.loads(page.page.input_value("#request")) == square()
    asset = httpx.get(f"{server.base}/assets/plotly.min.js", timeout=10)
    assert asset.status_code == 200 and "max-age" in asset.headers["cache-control"]


def test_a_plan_of_the_square_draws_every_trace_and_downloads(
    page: Page, server: LiveServer, tmp_path: Path
) -> None:
    doc = square()
    reference = httpx.post(f"{server.base}/v1/plan", json=doc, timeout=60).json()
    n = len(reference["time_from_start"])
    joints = reference["joint_names"]
    page.page.click("#load-example")
    page.plan()

    for plot_id in TIME_PLOTS:
        traces = page.traces(plot_id)
        data = [t for t in traces if t["dash"] != "dash"]
        limits = [t for t in traces if t["dash"] == "dash"]
        # One trace per joint, one dashed limit trace (lower and upper bound) per joint.
        assert [t["name"] for t in data] == joints, plot_id
        assert [t["name"] for t in limits] == [f"{j} limits" for j in joints], plot_id
        expected_points = n - 1 if plot_id == "plot-jerks" else n
        assert {t["n"] for t in data} == {expected_points}, plot_id
    path = page.traces("plot-path")
    assert [t["name"] for t in path] == ["requested waypoints", "traced path (FK of the samples)"]
    assert path[0]["n"] == len(doc["waypoints"])
    assert {t["type"] for t in path} == {"scatter3d"}

    assert page.page.is_visible("#summary") and not page.page.is_visible("#error")
    summary = page.page.inner_text("#summary")
    assert "Ratio to time-optimal" in summary and "Warnings" in summary
    assert page.page.locator("#utilisation tbody tr").count() == 6

    with page.page.expect_download() as dl:
        page.page.click("#download-csv")
    rows = list(csv.reader(Path(dl.value.path()).read_text().splitlines()))
    speed_column = len(reference.get("tool_speed") or []) == n
    assert rows[0][:2] == ["time_from_start", f"{joints[0]}_position"]
    assert len(rows[0]) == 19 + speed_column
    if speed_column:
        assert rows[0][-1] == "tool_speed"
        assert [float(r[-1]) for r in rows[1:]] == reference["tool_speed"]
    assert len(rows) == n + 1
    assert float(rows[-1][0]) == pytest.approx(reference["time_from_start"][-1], abs=1e-12)
    with page.page.expect_download() as dl:
        page.page.click("#download-json")
    assert dl.value.suggested_filename == "trajectory.json"
    downloaded = json.loads(Path(dl.value.path()).read_text())
    assert downloaded["time_from_start"] == reference["time_from_start"]


def test_an_unreachable_waypoint_shows_the_error_and_marks_the_waypoint(page: Page) -> None:
    doc = copy.deepcopy(square())
    doc["waypoints"][7]["position"]["x"] += 3.0  # 3 m further than the arm reaches
    page.expected_console.append("status of 422")  # Chromium logs the refused POST
    page.plan(doc, expect="error")
    assert page.page.is_visible("#error") and not page.page.is_visible("#summary")
    text = page.page.inner_text("#error")
    assert "422" in text and "waypoint 7 is unreachable" in text
    assert "body → waypoints → 7" in text
    assert "7" in page.page.inner_text("#failing-waypoint")
    names = [t["name"] for t in page.traces("plot-path")]
    assert names == ["requested waypoints", "failing waypoint 7"]
    for plot_id in TIME_PLOTS + PROCESS_PLOTS:
        assert page.traces(plot_id) == [], "a failed plan leaves no stale trajectory plotted"
    assert not page.page.is_visible("#process")
    assert page.page.is_disabled("#download-csv")


def test_a_request_that_is_not_json_is_refused_in_the_page(page: Page) -> None:
    page.page.fill("#request", '{"waypoints": [')
    page.page.click("#plan")
    page.page.wait_for_selector("#status[data-state=error]")
    assert "not valid JSON" in page.page.inner_text("#error")


# ---------------------------------------------------------------------------- process paths
def corners() -> dict[str, Any]:
    """The square's four corners and its last waypoint, sampled between them (densify)."""
    doc = copy.deepcopy(square())
    return {"robot": doc["robot"], "waypoints": [doc["waypoints"][i] for i in (0, 25, 50, 75, 99)]}


def process_request() -> dict[str, Any]:
    """The corners with blends, segment speeds, a tool speed limit and some free rotation."""
    doc = corners()
    wps = doc["waypoints"]
    for i, radius in ((1, 0.01), (2, 0.02), (3, 0.01)):
        wps[i]["blend_radius"] = radius
    wps[0]["speed"] = 0.05
    wps[2]["speed"] = 0.08
    wps[0]["orientation_tolerance"] = {"about_tool_z": 0.0}  # the first one held as given
    doc["orientation_tolerance"] = {"about_tool_z": 0.5}
    doc["tool_limits"] = {"linear_speed": 0.12}
    return doc


def without_process_fields(response: dict[str, Any]) -> dict[str, Any]:
    """``response`` as a service from before issue 11 answers it."""
    out = copy.deepcopy(response)
    for key in PROCESS_FIELDS:
        out.pop(key, None)
    for key in PROCESS_DIAGNOSTICS:
        out["diagnostics"].pop(key, None)
    return out


def split(values: list[Any]) -> list[list[Any]]:
    """The pieces of a plotly trace's values, split at its None separators."""
    pieces: list[list[Any]] = [[]]
    for v in values:
        if v is None:
            pieces.append([])
        else:
            pieces[-1].append(v)
    return [p for p in pieces if p]


def xyz(waypoint: dict[str, Any]) -> np.ndarray:
    """A request waypoint's position [m], shape (3,)."""
    return np.array([waypoint["position"][c] for c in "xyz"])


@pytest.fixture(scope="module")
def plain_corners(server: LiveServer) -> dict[str, Any]:
    """The service's plan of the corners without process fields (any service answers it)."""
    resp = httpx.post(f"{server.base}/v1/plan", json=corners(), timeout=60)
    assert resp.status_code == 200, resp.text
    return resp.json()


def test_the_process_fields_of_a_response_are_drawn_as_documented(
    page: Page, plain_corners: dict[str, Any]
) -> None:
    # A response with every process field set to values chosen here, so that each one's place
    # on the page is checked against a known value (the planner's own choices vary).
    body = without_process_fields(plain_corners)
    t = body["time_from_start"]
    wt = body["waypoint_times"]
    assert len(wt) == 5 and len(t) <= 5000  # drawn without a stride
    speed = [0.1 * math.sin(math.pi * ti / t[-1]) ** 2 for ti in t]
    rotations = [0.0, 0.5, -1.0, 2.0, 0.0]
    body["tool_speed"] = speed
    body["waypoint_rotations"] = rotations
    body["blend_deviations"] = [0.0, 0.001, 0.002, 0.0, 0.0]
    body["diagnostics"]["segment_speeds"] = [
        {"segment": 0, "requested": 0.05, "reached": 0.0496, "limited_by": None, "joint": None},
        {"segment": 1, "requested": 0.08, "reached": 0.031, "limited_by": "velocity", "joint": 4},
        {"segment": 2, "requested": None, "reached": 0.2, "limited_by": None, "joint": None},
        {"segment": 3, "requested": 0.05, "reached": 0.045, "limited_by": "linear_acceleration",
         "joint": None},
    ]  # fmt: skip
    body["diagnostics"]["blends"] = [
        {"waypoint": 1, "requested": 0.01, "radius": 0.01, "deviation": 0.001},
        {"waypoint": 2, "requested": 0.02, "radius": 0.015, "deviation": 0.002},
        {"waypoint": 3, "requested": 0.01, "radius": 0.0, "deviation": 0.0},  # reduced to none
    ]
    body["diagnostics"]["tool_limits"] = {
        "linear_speed": 0.12, "angular_speed": None, "linear_acceleration": None,
        "angular_acceleration": None,
    }  # fmt: skip
    page.answer_plans_with(body)
    doc = corners()
    page.plan(doc)

    speed_traces = page.traces("plot-tool-speed")
    assert [(s["name"], s["dash"]) for s in speed_traces] == [
        ("tool speed", "solid"), ("requested segment speed", "dash"),
        ("reached segment speed", "dot"), ("tool speed limit", "dash"),
    ]  # fmt: skip
    drawn = page.trace_data("plot-tool-speed", "tool speed")
    assert drawn == {"x": t, "y": speed}
    # Each requested speed a step over its segment's span, waypoint_times[i] .. [i + 1].
    step = page.trace_data("plot-tool-speed", "requested segment speed")
    assert split(step["x"]) == [[wt[0], wt[1]], [wt[1], wt[2]], [wt[3], wt[4]]]
    assert split(step["y"]) == [[0.05, 0.05], [0.08, 0.08], [0.05, 0.05]]
    limit = page.trace_data("plot-tool-speed", "tool speed limit")
    assert limit == {"x": [t[0], t[-1]], "y": [0.12, 0.12]}

    rotation = page.trace_data("plot-rotation", "rotation about tool z")
    assert rotation["x"] == wt
    assert rotation["y"] == pytest.approx([math.degrees(r) for r in rotations], abs=1e-12)

    # Two blended waypoints (the third's radius was reduced to 0): a marker and a circle each.
    path = {tr["name"]: tr for tr in page.traces("plot-path")}
    assert path["blended waypoints"]["n"] == 2
    ring = page.page.evaluate(
        """() => { const t = document.getElementById("plot-path").data
                       .find(d => d.name === "blend radii");
                   return [Array.from(t.x), Array.from(t.y), Array.from(t.z)]; }"""
    )
    circles = [np.array(c).T for c in zip(*(split(v) for v in ring), strict=True)]
    assert len(circles) == 2
    for circle, (k, radius) in zip(circles, ((1, 0.01), (2, 0.015)), strict=True):
        centre = xyz(doc["waypoints"][k])
        assert np.linalg.norm(circle - centre, axis=1) == pytest.approx(radius, abs=1e-12)
        # In the plane of the corner's two segments.
        normal = np.cross(xyz(doc["waypoints"][k - 1]) - centre,
                          xyz(doc["waypoints"][k + 1]) - centre)  # fmt: skip
        assert np.abs((circle - centre) @ normal) == pytest.approx(0.0, abs=1e-12)

    assert page.page.is_visible("#process")
    rows = page.table("#roll-table")
    assert [r[0] for r in rows] == ["0", "1", "2", "3", "4"]
    assert [r[2] for r in rows] == [f"{math.degrees(r):.2f}" for r in rotations]
    assert [r[4] for r in rows] == ["–", "10.000", "15.000 (requested 20.000)", "0.000 "
                                    "(requested 10.000)", "–"]  # fmt: skip
    assert [r[5] for r in rows] == ["0.000", "1.000", "2.000", "0.000", "0.000"]
    # Segments 1 and 3 fell short (segment 0's 0.8 % is within the planner's 1 %), one held by
    # joint 4's velocity, one by the tool's acceleration limit.
    short = page.page.locator("#segment-speeds li.short").all_inner_texts()
    joint = plain_corners["joint_names"][4]
    assert short == [
        "Segment 1 (waypoint 1 → 2): requested 80.0 mm/s, reached 31.0 mm/s; limited by the "
        f"velocity limit of {joint}.",
        "Segment 3 (waypoint 3 → 4): requested 50.0 mm/s, reached 45.0 mm/s; limited by the "
        "tool's linear acceleration limit.",
    ]
    assert "2 of 3 segments" in page.page.inner_text("#segment-speeds-summary")


@pytest.mark.parametrize("absent", ["missing", "empty", "null"])
def test_a_response_without_process_fields_draws_without_errors(
    page: Page, plain_corners: dict[str, Any], absent: str
) -> None:
    body = without_process_fields(plain_corners)
    if absent != "missing":
        value: Any = None if absent == "null" else []
        for key in PROCESS_FIELDS:
            body[key] = value
        for key in ("segment_speeds", "blends"):
            body["diagnostics"][key] = value
        body["diagnostics"]["tool_limits"] = None if absent == "null" else {}
    page.answer_plans_with(body)
    doc = corners()
    doc["waypoints"][1]["speed"] = 0.05  # as a newer request would ask it
    page.plan(doc)
    # The speed from the traced path instead, with the request's own speed dashed.
    names = [(s["name"], s["dash"]) for s in page.traces("plot-tool-speed")]
    assert names == [("tool speed (finite differences of FK)", "solid"),
                     ("requested segment speed", "dash")]  # fmt: skip
    wt = body["waypoint_times"]
    step = page.trace_data("plot-tool-speed", "requested segment speed")
    assert step == {"x": [wt[1], wt[2], None], "y": [0.05, 0.05, None]}
    assert page.traces("plot-rotation") == []
    assert "blended waypoints" not in [s["name"] for s in page.traces("plot-path")]
    assert not page.page.is_visible("#process")
    assert "finite differences of the traced path" in page.page.inner_text("#summary-note")


def test_a_plan_with_blends_speeds_and_free_rotation_is_drawn(
    page: Page, server: LiveServer
) -> None:
    doc = process_request()
    resp = httpx.post(f"{server.base}/v1/plan", json=doc, timeout=120)
    assert resp.status_code == 200, resp.text
    reference = resp.json()
    t = np.array(reference["time_from_start"])
    assert len(t) <= 5000  # drawn without a stride
    page.plan(doc)

    # The speed plot: the tool speed, the requested speeds and the limit dashed.
    by_name = {s["name"]: s for s in page.traces("plot-tool-speed")}
    assert by_name["requested segment speed"]["dash"] == "dash"
    step = page.trace_data("plot-tool-speed", "requested segment speed")
    wt = reference["waypoint_times"]
    # A segment's requested speed: its own speed or the tool's linear speed limit, the smaller.
    cap = doc["tool_limits"]["linear_speed"]
    asked = [min(w.get("speed", cap), cap) for w in doc["waypoints"][:-1]]
    spans = [[wt[i], wt[i + 1]] for i, v in enumerate(asked) if v is not None]
    assert split(step["x"]) == spans
    assert split(step["y"]) == [[v, v] for v in asked if v is not None]
    assert by_name["tool speed limit"]["dash"] == "dash"
    limit = page.trace_data("plot-tool-speed", "tool speed limit")
    assert limit["y"] == [doc["tool_limits"]["linear_speed"]] * 2
    assert len(reference["tool_speed"]) == len(reference["time_from_start"])
    assert by_name["tool speed"]["dash"] == "solid"
    drawn = page.trace_data("plot-tool-speed", "tool speed")
    assert drawn == {"x": reference["time_from_start"], "y": reference["tool_speed"]}

    # The plotted speed is the tool point's: its integral over time is the length of the path
    # that forward kinematics of the joint samples traces (both to O(dt^2) on these samples).
    tool = forward_kinematics(load_robot(doc["robot"]), np.array(reference["positions"]))
    traced = float(np.linalg.norm(np.diff(tool[:, :3, 3], axis=0), axis=1).sum())
    v = np.array(drawn["y"])
    integral = float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)))
    assert integral == pytest.approx(traced, rel=1e-3)

    # One marker per blended waypoint of the request, none for the exact ones.
    blended = [i for i, w in enumerate(doc["waypoints"]) if w.get("blend_radius", 0) > 0]
    path = {s["name"]: s for s in page.traces("plot-path")}
    assert path["blended waypoints"]["n"] == len(blended)
    assert path["requested waypoints"]["n"] == len(doc["waypoints"])

    # One row per waypoint; the first one's orientation is held (0), the others within 0.5 rad.
    rows = page.table("#roll-table")
    assert [r[0] for r in rows] == [str(i) for i in range(len(doc["waypoints"]))]
    degrees = [float(r[2]) for r in rows]
    assert degrees[0] == 0.0
    assert max(abs(d) for d in degrees) <= math.degrees(0.5) + 0.005  # printed to 0.01 deg
    assert page.page.inner_text("#segment-speeds-summary")
