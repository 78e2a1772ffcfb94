"""One error body across the API: RFC 9457 problem details (type, title, status, detail, field)."""

from __future__ import annotations

import logging
from datetime import datetime
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.contract import iso_utc

log = logging.getLogger("yarn_margin.api")

PROBLEM_TYPES = "https://yarn-margin.example/problems/"


class ProblemDetails(BaseModel):
    """The body of every error answer (RFC 9457), served as ``application/problem+json``."""

    model_config = ConfigDict(extra="allow")

    type: str = Field(examples=[PROBLEM_TYPES + "unknown-spindle"])
    title: str
    status: int
    detail: str
    field: str | None = Field(default=None, description="the request field, parameter or header at fault")


_MEANINGS = {400: "The request is malformed", 401: "No API key, or one that is not valid",
             403: "The key's role may not do this", 404: "Not found (the detail names what)",
             413: "A body, upload or image above its limit", 415: "An upload that is not a JPEG or PNG image",
             422: "A field that is not valid (the problem's field names it)",
             503: "Not available now: no layout loaded, the schema behind, or busy (see Retry-After)"}


def problem_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for these error codes, each an ``application/problem+json`` ProblemDetails."""
    schema = ProblemDetails.model_json_schema()
    return {code: {"description": _MEANINGS[code], "content": {"application/problem+json": {"schema": schema}}}
            for code in codes}


class Problem(Exception):
    """An error to return as problem details."""

    def __init__(self, status: int, title: str, detail: str, field: str | None = None,
                 headers: dict[str, str] | None = None, kind: str | None = None,
                 extra: dict[str, Any] | None = None) -> None:
        super().__init__(detail)
        self.status, self.title, self.detail, self.field = status, title, detail, field
        self.headers = headers or {}
        self.kind = kind or title.lower().replace(" ", "-")
        self.extra = extra  # members beyond RFC 9457's (a failed measurement's picture)

    def response(self) -> JSONResponse:
        return problem_response(self.status, self.title, self.detail, self.field, self.headers, self.kind,
                                self.extra)


def clock_ahead(field: str, stamp: datetime, now: datetime, max_ahead_s: float) -> Problem:
    """The 422 for a time stamp from the future: how far ahead, of which clock, and what allows it."""
    ahead_s = (stamp - now).total_seconds()
    return Problem(422, "Clock ahead",
                   f"{field.rsplit('.', 1)[-1]} {iso_utc(stamp)} is {ahead_s:.0f} s ahead of the server clock "
                   f"({iso_utc(now)}); YARN_MAX_CLOCK_AHEAD_S allows {max_ahead_s:g} s. Check the sender's clock "
                   "(NTP).", field=field, kind="clock-ahead")


def problem_response(status: int, title: str, detail: str, field: str | None = None,
                     headers: dict[str, str] | None = None, kind: str | None = None,
                     extra: dict[str, Any] | None = None) -> JSONResponse:
    body: dict[str, Any] = {"type": PROBLEM_TYPES + (kind or title.lower().replace(" ", "-")), "title": title,
                            "status": status, "detail": detail}
    if field is not None:
        body["field"] = field
    if extra:
        body.update(extra)
    return JSONResponse(body, status_code=status, headers=headers, media_type="application/problem+json")


_TITLES = {400: "Bad request", 401: "Unauthorized", 403: "Forbidden", 404: "Not found", 405: "Method not allowed",
           406: "Not acceptable", 409: "Conflict", 413: "Payload too large", 415: "Unsupported media type",
           422: "Unprocessable content", 429: "Too many requests", 503: "Service unavailable"}


def _field(loc: tuple[Any, ...]) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path", "header", "form")]
    return ".".join(parts) if parts else ".".join(str(p) for p in loc)


def install(app: FastAPI) -> None:
    @app.exception_handler(Problem)
    async def _problem(_request: Request, exc: Problem) -> JSONResponse:
        return exc.response()

    @app.exception_handler(RequestValidationError)
    async def _validation(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = exc.errors()
        bad_json = next((e for e in errors if e.get("type") == "json_invalid"), None)
        if bad_json is not None:  # its loc is ("body", <character position>), not a field
            position = bad_json.get("loc", ("body", "?"))[-1]
            reason = (bad_json.get("ctx") or {}).get("error", "not JSON")
            return problem_response(422, "Invalid request", f"the body is not valid JSON: {reason} "
                                    f"(at character {position})", "body", kind="invalid-json")
        first = errors[0] if errors else {"loc": (), "msg": "invalid request"}
        field = _field(tuple(first.get("loc", ())))
        detail = "; ".join(f"{_field(tuple(e.get('loc', ())))}: {e.get('msg')}" for e in errors[:10])
        return problem_response(422, "Invalid request", detail, field, kind="invalid-request")

    @app.exception_handler(StarletteHTTPException)
    async def _http(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        title = _TITLES.get(exc.status_code, "Error")
        return problem_response(exc.status_code, title, str(exc.detail), headers=getattr(exc, "headers", None))

    @app.exception_handler(OperationalError)
    async def _database(request: Request, exc: OperationalError) -> JSONResponse:
        # The last resort when the database cannot take the request now: SQLite's write lock held past its
        # busy timeout (writes take it first, app.db.engine), or the database server gone. Nothing was
        # stored (the transaction rolled back), so the client may simply retry.
        busy = "locked" in str(exc.orig) or "busy" in str(exc.orig)
        log.warning("database %s on %s %s: %s", "busy" if busy else "unavailable", request.method,
                    request.url.path, str(exc.orig).strip()[:200])
        return problem_response(503, "Service unavailable",
                                "the database is busy; nothing was stored, retry shortly" if busy else
                                "the database is unavailable; nothing was stored, retry shortly",
                                headers={"Retry-After": "2" if busy else "10"},
                                kind="database-busy" if busy else "database-unavailable")

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return problem_response(500, "Internal error", "the service failed; the error is in its log",
                                kind="internal-error")
