"""The web page in a real browser: Playwright driving Debian's Chromium against the real server.

Every request that does not go to the loopback server is aborted and recorded, so the page is
shown to work with no internet (plotly.js comes from the service). Skipped, with the reason in
pytest's summary (-ra), when Chromium or Playwright is missing: ``apt-get install chromium``.
"""

from __future__ import annotations

import copy
import csv
import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
import pytest
from live_server import LiveServer, live_server

from api.examples import square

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
        self.page.on("pageerror", lambda exc: self.errors.append(str(exc)))
        self.page.route("**/*", self._guard)
        self.page.goto(f"{base}/")
        self.page.wait_for_selector("body[data-ready=true]")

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
    assert rows[0][:2] == ["time_from_start", f"{joints[0]}_position"] and len(rows[0]) == 19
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
    page.plan(doc, expect="error")
    assert page.page.is_visible("#error") and not page.page.is_visible("#summary")
    text = page.page.inner_text("#error")
    assert "422" in text and "waypoint 7 is unreachable" in text
    assert "body → waypoints → 7" in text
    assert "7" in page.page.inner_text("#failing-waypoint")
    names = [t["name"] for t in page.traces("plot-path")]
    assert names == ["requested waypoints", "failing waypoint 7"]
    for plot_id in TIME_PLOTS:
        assert page.traces(plot_id) == [], "a failed plan leaves no stale trajectory plotted"
    assert page.page.is_disabled("#download-csv")


def test_a_request_that_is_not_json_is_refused_in_the_page(page: Page) -> None:
    page.page.fill("#request", '{"waypoints": [')
    page.page.click("#plan")
    page.page.wait_for_selector("#status[data-state=error]")
    assert "not valid JSON" in page.page.inner_text("#error")
