"""ASGI middleware that guards every request and response, before any route code runs.

- `RequestGuards`: a body limit on every request, fitting what the route accepts (the upload
  routes keep `MAX_UPLOAD_BYTES` plus the multipart framing; everything else is small JSON, see
  `JSON_BODY_LIMIT_BYTES`). A `Content-Length` above the limit is refused at once, without reading;
  a chunked body is counted while it streams and cut off when it passes the limit. Either way the
  client gets 413 JSON naming the limit, before any parsing or password hashing. A NUL character in
  the path or a query parameter (`%00`) is a 422 naming the parameter (PostgreSQL cannot store NUL,
  SQLite would, and no name or filter of this service contains one).
- `SecurityHeaders`: `X-Content-Type-Options: nosniff`, `Referrer-Policy`, `X-Frame-Options` and
  a `Content-Security-Policy` with `frame-ancestors 'none'` on every response; HTML responses get a
  restrictive policy (same-origin resources only, no inline script), JSON and files a policy that
  allows nothing to run at all.
"""

from __future__ import annotations

import json
from urllib.parse import parse_qsl, unquote

from starlette.types import ASGIApp, Message, Receive, Scope, Send

JSON_BODY_LIMIT_BYTES = 64 * 1024
"""Every JSON body of the API fits: the largest is a method's `description` (at most 10 000
characters, up to 60 000 bytes when a client escapes each as `\\uXXXX`) with the other fields."""

MULTIPART_OVERHEAD_BYTES = 1 << 20
"""Room for the form fields and multipart framing around an upload of `MAX_UPLOAD_BYTES`."""

NOSNIFF = "nosniff"
REFERRER_POLICY = "no-referrer"
CSP_HTML = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)
CSP_OTHER = "default-src 'none'; frame-ancestors 'none'; sandbox"
CSP_API_DOCS = (
    # The Swagger UI and ReDoc pages start themselves with an inline script (their bundles are
    # served from this site, `app.core.apidocs`; ReDoc runs a blob: worker); the exception is for
    # those pages only, still framed by no one.
    "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; worker-src 'self' blob:; "
    "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)


async def _send_json(send: Send, status: int, code: str, detail: str) -> None:
    body = json.dumps({"error": code, "detail": detail}).encode("utf-8")
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode("ascii")),
                (b"connection", b"close"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


def _nul_parameter(scope: Scope) -> str | None:
    """The name of the path or query parameter holding a NUL character, if any."""
    if "\x00" in unquote(scope.get("raw_path", b"").decode("latin-1")) or "\x00" in scope.get("path", ""):
        return "path"
    query = scope.get("query_string", b"").decode("latin-1")
    if "%00" not in query and "\x00" not in query:
        return None
    for key, value in parse_qsl(query, keep_blank_values=True):
        if "\x00" in key or "\x00" in value:
            return key.replace("\x00", "\\x00") or "query"
    return "query"


class RequestGuards:
    """Body limits (413) and NUL characters in the URL (422) for every HTTP request."""

    def __init__(self, app: ASGIApp, *, upload_limit_bytes: int, upload_prefixes: tuple[str, ...]) -> None:
        self.app = app
        self.upload_limit_bytes = upload_limit_bytes + MULTIPART_OVERHEAD_BYTES
        self.upload_prefixes = upload_prefixes

    def limit_for(self, scope: Scope) -> tuple[int, str, str]:
        """(body limit in bytes, the name of the limit, the error code) for this request."""
        if scope["method"] == "POST" and scope["path"].rstrip("/") in self.upload_prefixes:
            return self.upload_limit_bytes, "MAX_UPLOAD_BYTES plus 1 MiB of form fields", "upload_too_large"
        return JSON_BODY_LIMIT_BYTES, "the JSON body limit", "payload_too_large"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        parameter = _nul_parameter(scope)
        if parameter is not None:
            await _send_json(send, 422, "invalid_request", f"{parameter}: NUL characters are not allowed")
            return
        limit, name, code = self.limit_for(scope)
        detail = f"request body larger than {limit} bytes ({name})"
        for key, value in scope.get("headers", []):
            if key != b"content-length":
                continue
            if not value.isdigit():
                await _send_json(send, 400, "bad_request", "Content-Length is not a whole number of bytes")
                return
            if int(value) > limit:
                await _send_json(send, 413, code, detail)
                return
        received = 0
        refused = False
        response_started = False

        async def limited_receive() -> Message:
            nonlocal received, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    refused = True
                    if not response_started:
                        await _send_json(send, 413, code, detail)
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal response_started
            if refused:
                return  # the 413 has been sent; drop whatever the route answers to the cut-off body
            if message["type"] == "http.response.start":
                response_started = True
            await send(message)

        await self.app(scope, limited_receive, guarded_send)


def _header(headers: list[tuple[bytes, bytes]], name: bytes) -> bytes | None:
    for key, value in headers:
        if key.lower() == name:
            return value
    return None


class SecurityHeaders:
    """Adds the security headers (module docstring) to every HTTP response that lacks them."""

    def __init__(self, app: ASGIApp, *, docs_paths: tuple[str, ...] = ()) -> None:
        self.app = app
        self.docs_paths = docs_paths

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        docs = scope["path"] in self.docs_paths

        async def with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                content_type = (_header(headers, b"content-type") or b"").lower()
                if docs:
                    policy = CSP_API_DOCS
                elif content_type.startswith(b"text/html"):
                    policy = CSP_HTML
                else:
                    policy = CSP_OTHER
                for name, value in (
                    (b"x-content-type-options", NOSNIFF),
                    (b"referrer-policy", REFERRER_POLICY),
                    (b"x-frame-options", "DENY"),
                    (b"content-security-policy", policy),
                ):
                    if _header(headers, name) is None:
                        headers.append((name, value.encode("ascii")))
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, with_headers)
