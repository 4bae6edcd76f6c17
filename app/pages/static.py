"""The stylesheet, served with cache headers: a day of caching, then revalidated (ETag)."""

from __future__ import annotations

from starlette.responses import Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

STATIC_MAX_AGE_S = 86400


class CachedStatic(StaticFiles):
    async def get_response(self, path: str, scope: Scope) -> Response:
        response = await super().get_response(path, scope)
        if response.status_code in (200, 304):
            response.headers["Cache-Control"] = f"public, max-age={STATIC_MAX_AGE_S}"
            response.headers["X-Content-Type-Options"] = "nosniff"
        return response
