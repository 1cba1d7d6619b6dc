"""The web page: ``GET /`` (api/static/index.html) and plotly.js served from the installed package.

Nothing on the page comes from the internet: plotly.js is the ``plotly`` wheel's own bundle
(``plotly/package_data/plotly.min.js``), streamed from disk at :data:`PLOTLY_PATH` with an
ETag and a day of caching; the page's own script and style sheet are under ``/static``.
"""

from __future__ import annotations

import hashlib
import importlib.util
from functools import lru_cache
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, RedirectResponse, Response

from .errors import problem

STATIC_DIR = Path(__file__).parent / "static"
PLOTLY_PATH = "/assets/plotly.min.js"
#: plotly.js changes only with the installed package, so a browser may keep it for a day.
ASSET_CACHE = "public, max-age=86400"


@lru_cache(maxsize=1)
def plotly_js() -> tuple[Path, str] | None:
    """The installed plotly.js bundle and its ETag, or None when ``plotly`` is not installed."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(next(iter(spec.submodule_search_locations))) / "package_data" / "plotly.min.js"
    if not path.is_file():
        return None
    st = path.stat()
    tag = hashlib.sha256(f"{path}:{st.st_size}:{st.st_mtime_ns}".encode()).hexdigest()[:32]
    return path, f'"{tag}"'


def install_web(app: FastAPI) -> None:
    """Add ``/`` and :data:`PLOTLY_PATH` (both left out of the OpenAPI schema)."""

    @app.get("/", include_in_schema=False)
    async def index() -> Response:
        page = STATIC_DIR / "index.html"
        if page.is_file():
            # no-cache: revalidate (the ETag makes that cheap) so a new page shows at once.
            return FileResponse(page, headers={"Cache-Control": "no-cache"})
        return RedirectResponse("/docs")

    @app.get(PLOTLY_PATH, include_in_schema=False)
    async def plotly_asset(request: Request) -> Response:
        found = plotly_js()
        if found is None:
            msg = "plotly.js is not installed (pip install plotly)"
            raise problem(503, "assets-missing", f"The viewer is unavailable: {msg}.",
                          [(("server",), "assets_missing", msg)])  # fmt: skip
        path, etag = found
        headers = {"Cache-Control": ASSET_CACHE, "ETag": etag}
        if etag in request.headers.get("if-none-match", ""):
            return Response(status_code=304, headers=headers)
        return FileResponse(path, media_type="text/javascript", headers=headers)
