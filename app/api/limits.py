"""Limits checked before a request body is read (issue 14): the API key of a write, and the body's size.

Without these, an unauthenticated 200 MB upload was spooled to /tmp in full before its 401, and a 30 MB
upload got its 413 only after the whole body had arrived. A pure ASGI middleware, so that it runs before
FastAPI touches the body:

- a write (POST, PUT, PATCH, DELETE) with no key, or a key that is not valid, is a 401 at once (which role
  it needs is still the route's business: 403 comes from there);
- a declared ``Content-Length`` above the route's limit is a 413 at once;
- a body sent without a length (chunked) is counted as it arrives and cut off at the limit with a 413.

The limits: ``POST /measure`` takes up to four files of YARN_MAX_UPLOAD_BYTES each, plus the form's
overhead; every other body is JSON of at most YARN_MAX_BODY_BYTES.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from starlette.exceptions import HTTPException

from app.api.deps import WRITE_METHODS, invalid_key, missing_key, presented_key, role_of
from app.api.errors import problem_response
from app.settings import ServiceSettings

Scope = MutableMapping[str, Any]
ASGIApp = Callable[[Scope, Callable[..., Any], Callable[..., Any]], Awaitable[None]]

FORM_OVERHEAD_BYTES = 64 * 1024  # multipart boundaries, headers and the small form fields of /measure
UPLOAD_FILES = 4  # frame or left + right, and a calibration


def body_limit(settings: ServiceSettings, path: str) -> int:
    """The largest body a route accepts, in bytes."""
    if path == "/measure":
        return UPLOAD_FILES * settings.max_upload_bytes + FORM_OVERHEAD_BYTES
    return settings.max_body_bytes


class BodyGate:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Callable[..., Any], send: Callable[..., Any]) -> None:
        if scope["type"] != "http" or scope["method"] not in WRITE_METHODS:
            await self.app(scope, receive, send)
            return
        settings: ServiceSettings = scope["app"].state.settings
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        refusal = _refusal(settings, scope["path"], headers)
        if refusal is not None:
            await refusal(scope, receive, send)
            return
        limit = body_limit(settings, scope["path"])
        received = 0

        async def counted() -> dict[str, Any]:
            nonlocal received
            message: dict[str, Any] = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise HTTPException(413, _too_large(scope["path"], limit))
            return message

        await self.app(scope, counted, send)


def _refusal(settings: ServiceSettings, path: str, headers: dict[str, str]) -> Any:
    """The response that refuses this write before its body is read, or None."""
    key = presented_key(headers.get("x-api-key"), headers.get("authorization"))
    if key is None:
        return missing_key().response()
    if role_of(settings, key) is None:
        return invalid_key().response()
    declared = headers.get("content-length")
    if declared is not None:
        if not declared.isdigit():
            return problem_response(400, "Bad request", f"Content-Length {declared[:40]!r} is not a number",
                                    field="Content-Length", kind="bad-request")
        limit = body_limit(settings, path)
        if int(declared) > limit:
            return problem_response(413, "Payload too large", _too_large(path, limit), field="Content-Length",
                                    kind="too-large")
    return None


def _too_large(path: str, limit: int) -> str:
    setting = "4 x YARN_MAX_UPLOAD_BYTES" if path == "/measure" else "YARN_MAX_BODY_BYTES"
    return f"the request body is larger than {limit} bytes, the limit of {path} ({setting})"
