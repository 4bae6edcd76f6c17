"""The API documentation works offline: /api/docs (Swagger UI) and /api/redoc (ReDoc) reference only
assets this server serves, and those assets load (issue 11)."""

from __future__ import annotations

import re
from typing import Any

import pytest

ASSET = re.compile(r"""(?:src|href)\s*=\s*["']([^"']+)["']|url:\s*'([^']+)'""")


def referenced_urls(html: str) -> list[str]:
    return [a or b for a, b in ASSET.findall(html)]


@pytest.mark.parametrize(("page", "assets"), [("/api/docs", 3), ("/api/redoc", 2)])
def test_docs_pages_reference_only_local_assets_that_load(client: Any, page: str, assets: int) -> None:
    response = client.get(page)
    assert response.status_code == 200 and response.headers["content-type"].startswith("text/html")
    html = response.text
    # nothing from a CDN or a font service: no absolute URL at all in the page
    assert "http://" not in html and "https://" not in html and "//cdn" not in html
    urls = [url for url in referenced_urls(html) if url != "/api/openapi.json"]
    assert len(urls) == assets, urls  # swagger: js, css, favicon; redoc: js, favicon
    for url in urls:
        assert url.startswith("/api/docs/static/"), url
        asset = client.get(url)
        assert asset.status_code == 200 and len(asset.content) > 1000, url
    assert "/api/openapi.json" in html
    assert client.get("/api/openapi.json").json()["info"]["title"] == "drivebench"


def test_swagger_ui_does_not_ask_an_online_validator(client: Any) -> None:
    assert '"validatorUrl": null' in client.get("/api/docs").text
