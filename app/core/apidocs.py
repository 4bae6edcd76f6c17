"""The API's documentation pages, served without internet: Swagger UI at `/api/docs` and ReDoc at
`/api/redoc`, their JavaScript, CSS and icon from the `fastapi-offline` package's files (mounted at
`/api/docs/static`). FastAPI's own pages load those assets from a CDN, so on a machine without
internet they are blank. The OpenAPI schema itself is at `/api/openapi.json`."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from fastapi import FastAPI
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

DOCS_URL = "/api/docs"
REDOC_URL = "/api/redoc"
STATIC_URL = "/api/docs/static"


def static_dir() -> Path:
    """The directory of the packaged Swagger UI / ReDoc assets."""
    return Path(str(files("fastapi_offline") / "static"))


def install_api_docs(app: FastAPI) -> None:
    """Add the documentation pages to `app` (created with `docs_url=None, redoc_url=None`)."""
    openapi_url = app.openapi_url or "/api/openapi.json"
    app.mount(STATIC_URL, StaticFiles(directory=static_dir()), name="api-docs-static")

    @app.get(DOCS_URL, include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=openapi_url,
            title=f"{app.title} API",
            swagger_js_url=f"{STATIC_URL}/swagger-ui-bundle.js",
            swagger_css_url=f"{STATIC_URL}/swagger-ui.css",
            swagger_favicon_url=f"{STATIC_URL}/favicon.png",
            oauth2_redirect_url=None,
            # Swagger UI would otherwise fetch a validity badge from validator.swagger.io
            swagger_ui_parameters={"validatorUrl": None},
        )

    @app.get(REDOC_URL, include_in_schema=False)
    def redoc() -> HTMLResponse:
        return get_redoc_html(
            openapi_url=openapi_url,
            title=f"{app.title} API",
            redoc_js_url=f"{STATIC_URL}/redoc.standalone.js",
            redoc_favicon_url=f"{STATIC_URL}/favicon.png",
            with_google_fonts=False,
        )
