"""HTTP caching of read endpoints: a strong `ETag` from the body, `If-None-Match` answered with 304,
and `Cache-Control` that lets shared caches keep an anonymous response for a few seconds.

The ETag is the hash of the exact bytes sent, so it changes whenever anything on the page changes
(a new result, a publication, an expiry) and needs no invalidation. A response that depends on the
reader (a token: owners see their anonymous entries' names, `mine=true`) is `private`.
"""

from __future__ import annotations

import hashlib

from fastapi import Request
from fastapi.responses import Response
from pydantic import BaseModel

PUBLIC_MAX_AGE_S = 10
VARY = "Authorization, Cookie"


def etag_of(body: bytes) -> str:
    return '"' + hashlib.sha256(body).hexdigest()[:32] + '"'


def _matches(if_none_match: str, etag: str) -> bool:
    """RFC 9110 §13.1.2: weak comparison of every listed tag; `*` matches any."""
    wanted = etag.removeprefix("W/")
    for tag in if_none_match.split(","):
        tag = tag.strip()
        if tag == "*" or tag.removeprefix("W/") == wanted:
            return True
    return False


def cached_json(request: Request, payload: BaseModel, *, public: bool) -> Response:
    """`payload` as JSON with an ETag; 304 when the client already has these bytes."""
    body = payload.model_dump_json().encode()
    etag = etag_of(body)
    headers = {
        "ETag": etag,
        "Cache-Control": f"public, max-age={PUBLIC_MAX_AGE_S}" if public else "private, no-cache",
        "Vary": VARY,
    }
    if _matches(request.headers.get("if-none-match", ""), etag):
        return Response(status_code=304, headers=headers)
    return Response(body, media_type="application/json", headers=headers)
