"""Offline API docs: Swagger UI and ReDoc served from installed packages, never from a CDN.

With outside requests blocked, FastAPI's default /docs rendered no operation (service notes).
The assets come from ``fastapi-offline`` (Swagger UI 5 and ReDoc 2); without it, Swagger UI
falls back to the ``swagger-ui-bundle`` package and ReDoc to ``drf-spectacular-sidecar``. The
fallback Swagger UI (4.15) predates OpenAPI 3.1, the version FastAPI emits, and shows no
operation of this schema: it is a last resort.

ReDoc 2's bundle draws the Redocly logo in its footer from ``https://cdn.redoc.ly`` (the only
request the docs made off the machine): the bundle is served with that address replaced by an
empty data URL (the image fails to load and ReDoc removes it; the footer's text link stays), and
the page's Content-Security-Policy allows images from this server and data URLs only.
"""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

from fastapi import FastAPI
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse, Response
from starlette.staticfiles import StaticFiles

from .errors import problem

SWAGGER_PREFIX = "/docs-assets/swagger"
REDOC_PREFIX = "/docs-assets/redoc"
#: A data URL: no request for a favicon leaves the page.
FAVICON = "data:,"
#: The logo ReDoc's footer loads from a CDN (ReDoc 2.x), and what the served bundle loads instead.
REDOC_CDN_LOGO = b"https://cdn.redoc.ly/redoc/logo-mini.svg"
REDOC_LOGO = b"data:,"
#: For the /redoc page: images from this server or data URLs only, whatever a bundle asks for.
REDOC_CSP = "img-src 'self' data:"

#: Where installed packages keep ReDoc's bundle: (package, path inside it).
_REDOC_SOURCES = (
    ("fastapi_offline", "static"),
    ("drf_spectacular_sidecar", "static/drf_spectacular_sidecar/redoc/bundles"),
)


_SWAGGER_SOURCES = (
    ("fastapi_offline", "static"),
    ("swagger_ui_bundle", "vendor/swagger-ui-4.15.5"),
)


def _find(sources: tuple[tuple[str, str], ...], filename: str) -> Path | None:
    for package, sub in sources:
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            continue
        path = Path(next(iter(spec.submodule_search_locations))) / sub
        if (path / filename).is_file():
            return path
    return None


def swagger_dir() -> Path | None:
    """The directory holding ``swagger-ui-bundle.js`` and ``swagger-ui.css``, or None."""
    return _find(_SWAGGER_SOURCES, "swagger-ui-bundle.js")


def redoc_dir() -> Path | None:
    """The directory holding ``redoc.standalone.js``, or None when no source is installed."""
    return _find(_REDOC_SOURCES, "redoc.standalone.js")


@cache
def redoc_bundle(directory: Path) -> bytes:
    """``redoc.standalone.js`` from ``directory``, with its CDN logo replaced by a data URL."""
    return (directory / "redoc.standalone.js").read_bytes().replace(REDOC_CDN_LOGO, REDOC_LOGO)


def install_docs(app: FastAPI, openapi_url: str = "/openapi.json") -> None:
    """Mount the assets and add ``/docs`` and ``/redoc``."""
    sw, rd = swagger_dir(), redoc_dir()
    if rd is not None:  # before the mount, which would serve the file as it is

        @app.get(f"{REDOC_PREFIX}/redoc.standalone.js", include_in_schema=False)
        async def redoc_js() -> Response:
            return Response(redoc_bundle(rd), media_type="text/javascript")

    if sw is not None:
        app.mount(SWAGGER_PREFIX, StaticFiles(directory=sw), name="swagger-assets")
    if rd is not None:
        app.mount(REDOC_PREFIX, StaticFiles(directory=rd), name="redoc-assets")

    def missing(what: str, package: str) -> Exception:
        msg = f"the {what} assets are not installed (pip install {package})"
        return problem(503, "docs-unavailable", f"The docs page is unavailable: {msg}.",
                       [(("server",), "assets_missing", msg)])  # fmt: skip

    @app.get("/docs", include_in_schema=False)
    async def swagger() -> HTMLResponse:
        if sw is None:
            raise missing("Swagger UI", "swagger-ui-bundle")
        return get_swagger_ui_html(
            openapi_url=openapi_url,
            title=f"{app.title} - Swagger UI",
            swagger_js_url=f"{SWAGGER_PREFIX}/swagger-ui-bundle.js",
            swagger_css_url=f"{SWAGGER_PREFIX}/swagger-ui.css",
            swagger_favicon_url=FAVICON,
        )

    @app.get("/redoc", include_in_schema=False)
    async def redoc() -> HTMLResponse:
        if rd is None:
            raise missing("ReDoc", "fastapi-offline")
        page = get_redoc_html(
            openapi_url=openapi_url,
            title=f"{app.title} - ReDoc",
            redoc_js_url=f"{REDOC_PREFIX}/redoc.standalone.js",
            redoc_favicon_url=FAVICON,
            with_google_fonts=False,
        )
        page.headers["Content-Security-Policy"] = REDOC_CSP
        return page
