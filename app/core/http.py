"""HTTP caching of read endpoints: a strong `ETag` from the body, `If-None-Match` answered with 304,
and `Cache-Control` that lets shared caches keep an anonymous response for a few seconds.

The ETag is the hash of the exact bytes sent, so it changes whenever anything on the page changes
(a new result, a publication, an expiry) and needs no invalidation. A response that depends on the
reader (a token: owners see their anonymous entries' names, `mine=true`) is `private`.
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from fastapi import Request
from fastapi.responses import Response
from pydantic import BaseModel
from starlette.types import ASGIApp, Receive, Scope, Send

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


@dataclass(frozen=True)
class Rendered:
    """A response body kept for replay: its ETag, media type and the headers its route set."""

    body: bytes
    etag: str
    media_type: str = "application/json"
    headers: tuple[tuple[str, str], ...] = ()


class MicroCache:
    """Rendered public responses kept for `ttl_s` seconds per key (path and query), at most
    `max_entries` of them (the oldest go first). Thread-safe: sync endpoints run in threads.

    Single flight: when an entry expires, the first reader renders it again while the others keep
    getting the previous rendering (for at most `STALE_S` more), so an expiry under load costs one
    render, not one per waiting client."""

    STALE_S = 5.0

    def __init__(self, ttl_s: float, max_entries: int = 512) -> None:
        self.ttl_s = ttl_s
        self.max_entries = max_entries
        self._items: dict[str, tuple[float, Rendered]] = {}
        self._refreshing: set[str] = set()
        self._lock = threading.Lock()

    def get(self, key: str) -> Rendered | None:
        """The rendering to serve, or None: the caller renders (and `put`s) it."""
        if self.ttl_s <= 0:
            return None
        now = time.monotonic()
        with self._lock:
            item = self._items.get(key)
            if item is None:
                return None
            age = now - item[0]
            if age <= self.ttl_s:
                return item[1]
            if age <= self.ttl_s + self.STALE_S:
                if key in self._refreshing:
                    return item[1]  # someone is rendering it again: the previous one meanwhile
                self._refreshing.add(key)
            return None

    def peek(self, key: str) -> Rendered | None:
        """Like `get`, but never makes the caller the one to render (for the middleware, which
        cannot render: its miss goes on to the endpoint, whose `get` takes the refresh)."""
        if self.ttl_s <= 0:
            return None
        now = time.monotonic()
        with self._lock:
            item = self._items.get(key)
            if item is None:
                return None
            age = now - item[0]
            if age <= self.ttl_s or (age <= self.ttl_s + self.STALE_S and key in self._refreshing):
                return item[1]
            return None

    def serve(self, key: str) -> tuple[Rendered | None, bool]:
        """For the middleware, before routing: (the rendering to serve, None when there is none)
        and whether this request is the one to render it again. After the TTL the first caller
        takes the refresh and goes on to the endpoint (`REFRESH_STATE`); everyone else keeps
        getting the previous rendering from here, without a thread or a database slot, until the
        new one is put (for at most `STALE_S`)."""
        if self.ttl_s <= 0:
            return None, False
        now = time.monotonic()
        with self._lock:
            item = self._items.get(key)
            if item is None:
                return None, False
            age = now - item[0]
            if age <= self.ttl_s:
                return item[1], False
            if age <= self.ttl_s + self.STALE_S:
                if key in self._refreshing:
                    return item[1], False
                self._refreshing.add(key)
                return None, True
            return None, False

    def clear(self) -> None:
        """Forget every rendering (after this process committed a change: read your writes)."""
        with self._lock:
            self._items.clear()
            self._refreshing.clear()

    def put(self, key: str, rendered: Rendered) -> None:
        if self.ttl_s <= 0:
            return
        with self._lock:
            self._refreshing.discard(key)
            self._items.pop(key, None)
            self._items[key] = (time.monotonic(), rendered)
            while len(self._items) > self.max_entries:
                oldest = next(iter(self._items))
                self._items.pop(oldest)
                self._refreshing.discard(oldest)


REFRESH_STATE = "public_cache_refresh"
"""`request.state` attribute the middleware sets on the request that took a refresh (`MicroCache.serve`)."""


def _cached(request: Request, cache: MicroCache, key: str) -> Rendered | None:
    """The rendering an endpoint may answer with, or None: it renders (and `put`s) it."""
    if getattr(request.state, REFRESH_STATE, None) == key:
        return None  # the middleware made this request the one to render it again
    return cache.get(key)


def render_json(payload: BaseModel) -> Rendered:
    body = payload.model_dump_json().encode()
    return Rendered(body, etag_of(body))


def public_json(request: Request, render: Callable[[], BaseModel], *, public: bool) -> Response:
    """`render()`'s JSON with an ETag; a public (anonymous) response comes from the process's
    micro-cache (`app.state.public_cache`) when it was rendered less than `PUBLIC_CACHE_S` ago."""
    cache: MicroCache = request.app.state.public_cache
    key = f"{request.url.path}?{request.url.query}"
    rendered = _cached(request, cache, key) if public else None
    if rendered is None:
        rendered = render_json(render())
        if public:
            cache.put(key, rendered)
    return cached_json(request, rendered, public=public)


def anonymous(request: Request) -> bool:
    """No credentials of any kind (no `Authorization`, no cookie): what `PublicPageCache` serves."""
    return "authorization" not in request.headers and "cookie" not in request.headers


# Headers of a rendered page that are replayed with it; anything else it set (a cookie above all)
# makes it unfit to share.
_REPLAYED = frozenset({"content-security-policy", "referrer-policy", "x-content-type-options"})


def public_page(request: Request, render: Callable[[], Response]) -> Response:
    """An HTML page with an ETag; for an anonymous reader it comes from the process's micro-cache
    when rendered less than `PUBLIC_CACHE_S` ago. A rendering is shared only when it is a 200 that
    sets no cookie and was made for a reader without credentials: a page for a logged-in user, or
    one carrying a CSRF token (which sets the session cookie), is never kept."""
    cache: MicroCache = request.app.state.public_cache
    public = anonymous(request)
    key = f"{request.url.path}?{request.url.query}"
    rendered = _cached(request, cache, key) if public else None
    if rendered is None:
        response = render()
        names = {name.lower() for name in response.headers}
        if (
            not public
            or response.status_code != 200
            or names - _REPLAYED - {"content-type", "content-length"}
        ):
            response.headers["Cache-Control"] = "private, no-cache"
            response.headers["Vary"] = VARY
            return response
        rendered = Rendered(
            bytes(response.body),
            etag_of(bytes(response.body)),
            media_type=response.media_type or "text/html",
            headers=tuple((k, v) for k, v in response.headers.items() if k.lower() in _REPLAYED),
        )
        cache.put(key, rendered)
    return replay(request, rendered)


def replay(request: Request, rendered: Rendered) -> Response:
    """A public rendering with its ETag; 304 when the client already has these bytes."""
    headers = {
        **dict(rendered.headers),
        "ETag": rendered.etag,
        "Cache-Control": f"public, max-age={PUBLIC_MAX_AGE_S}",
        "Vary": VARY,
    }
    if _matches(request.headers.get("if-none-match", ""), rendered.etag):
        return Response(status_code=304, headers=headers)
    return Response(rendered.body, media_type=rendered.media_type, headers=headers)


def cached_json(request: Request, payload: BaseModel | Rendered, *, public: bool) -> Response:
    """`payload` as JSON with an ETag; 304 when the client already has these bytes."""
    rendered = payload if isinstance(payload, Rendered) else render_json(payload)
    body, etag = rendered.body, rendered.etag
    headers = {
        "ETag": etag,
        "Cache-Control": f"public, max-age={PUBLIC_MAX_AGE_S}" if public else "private, no-cache",
        "Vary": VARY,
    }
    if _matches(request.headers.get("if-none-match", ""), etag):
        return Response(status_code=304, headers=headers)
    return Response(body, media_type="application/json", headers=headers)


class PublicPageCache:
    """ASGI middleware answering anonymous GETs of cached public pages (JSON boards and the HTML
    leaderboard pages) before routing: no database slot, no session, no thread. Only what an
    endpoint put in the `MicroCache` under the same key
    (path and query) within its TTL is served; a request with credentials (an `Authorization`
    header or a cookie) always reaches its endpoint."""

    def __init__(self, app: ASGIApp, *, cache: MicroCache, prefixes: tuple[str, ...]) -> None:
        self.app = app
        self.cache = cache
        self.prefixes = prefixes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "GET" or not scope["path"].startswith(self.prefixes):
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers", []))
        if b"authorization" in headers or b"cookie" in headers:
            await self.app(scope, receive, send)
            return
        query = scope.get("query_string", b"").decode("latin-1")
        key = f"{scope['path']}?{query}"
        rendered, refresh = self.cache.serve(key)
        if rendered is None:
            if refresh:
                scope.setdefault("state", {})[REFRESH_STATE] = key
            await self.app(scope, receive, send)
            return
        response_headers = {
            **dict(rendered.headers),
            "ETag": rendered.etag,
            "Cache-Control": f"public, max-age={PUBLIC_MAX_AGE_S}",
            "Vary": VARY,
        }
        if _matches(headers.get(b"if-none-match", b"").decode("latin-1"), rendered.etag):
            await Response(status_code=304, headers=response_headers)(scope, receive, send)
            return
        await Response(rendered.body, media_type=rendered.media_type, headers=response_headers)(
            scope, receive, send
        )


FIGURE_MAX_AGE_S = 300
"""How long a browser or shared cache may keep a published figure: its bytes never change, but an
unpublished or hidden submission's figures must stop being served within minutes."""


def cached_bytes(request: Request, body: bytes, *, media_type: str, etag: str, public: bool) -> Response:
    """A stored file (a figure): public ones with `max-age` and an ETag (304 when the client has
    it); private ones `no-store`, so that no cache keeps what only the owner and admins may see."""
    if not public:
        return Response(
            body, media_type=media_type, headers={"Cache-Control": "private, no-store", "Vary": VARY}
        )
    headers = {"ETag": etag, "Cache-Control": f"public, max-age={FIGURE_MAX_AGE_S}", "Vary": VARY}
    if _matches(request.headers.get("if-none-match", ""), etag):
        return Response(status_code=304, headers=headers)
    return Response(body, media_type=media_type, headers=headers)
