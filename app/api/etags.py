"""Conditional reads: weak ETags and ``If-None-Match`` (the MES margin poll, the dashboard the shop page polls)."""

from __future__ import annotations

import hashlib

from fastapi import Response


def weak_etag(text: str) -> str:
    """A weak ETag naming ``text`` (whatever identifies the representation's meaning)."""
    return f'W/"{hashlib.sha256(text.encode()).hexdigest()[:20]}"'


def none_match(if_none_match: str, etag: str) -> bool:
    """RFC 9110 13.1.2: ``*`` matches any current representation, and the list's tags compare weakly
    (``W/"x"`` and ``"x"`` are the same tag), so a client that drops the ``W/`` still gets its 304."""
    if if_none_match.strip() == "*":
        return True
    opaque = etag.removeprefix("W/")
    return any(tag.strip().removeprefix("W/") == opaque for tag in if_none_match.split(","))


def conditional(body: str, etag: str, if_none_match: str | None) -> Response:
    """The JSON ``body`` with its ETag, or a 304 with no body when the client has it already."""
    headers = {"ETag": etag, "Cache-Control": "no-cache"}
    if if_none_match is not None and none_match(if_none_match, etag):
        return Response(status_code=304, headers=headers)
    return Response(body, media_type="application/json", headers=headers)
