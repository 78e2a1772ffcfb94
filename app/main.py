"""The FastAPI application: ``create_app(settings)`` builds it; ``app`` is the ASGI entry point
(``uvicorn app.main:app``), which builds it from the environment when the server starts, not at import."""

from __future__ import annotations

import logging
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from concurrent.futures import ProcessPoolExecutor
from contextlib import asynccontextmanager
from multiprocessing import get_context
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.gzip import GZipMiddleware
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from app import __version__
from app.api import errors
from app.api.deps import LoopReader
from app.api.limits import BodyGate
from app.api.routes import (
    admin,
    dashboard,
    health,
    machines,
    measure,
    measurements,
    metrics,
    predictions,
    spindles,
    ui,
    workers,
)
from app.db.engine import make_engine, make_sessionmaker
from app.db.gate import WriteGate
from app.db.migrate import SchemaError, check_at_head, upgrade
from app.layout import Layout, LayoutError, load_layout
from app.lifeline import die_with_parent
from app.settings import ServiceSettings, SettingsError
from app.store import sync_layout

log = logging.getLogger("yarn_margin")
GZIP_MIN_BYTES = 4096


def _prepare_database(settings: ServiceSettings) -> None:
    engine = make_engine(settings.database_url)
    try:
        if settings.auto_upgrade:
            upgrade(settings.database_url)
        check_at_head(engine, settings.database_url)
    finally:
        engine.dispose()


def create_app(settings: ServiceSettings | None = None, *, refuse_old_schema: bool = True) -> FastAPI:
    """Build the service. Settings are validated, the schema checked (or upgraded with YARN_AUTO_UPGRADE)
    and the layout loaded here, so that a bad start fails at once with a clear message.

    ``refuse_old_schema=False`` (plain ``uvicorn app.main:app``, which cannot refuse to start with a
    message): a schema that is behind starts the service degraded instead. ``/health`` answers,
    ``/health/ready`` is 503 naming the command to run, every other route is 503 problem+json, and the
    service recovers by itself once the schema is at head."""
    settings = settings or ServiceSettings.load()
    schema_problem: str | None = None
    try:
        _prepare_database(settings)
    except SchemaError as exc:
        if refuse_old_schema:
            raise
        schema_problem = str(exc)
        log.error("not serving until the schema is upgraded: %s", exc)
    layout = load_layout(settings.layout) if settings.layout else None

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        engine = make_engine(settings.database_url)
        app.state.engine = engine
        app.state.sessionmaker = make_sessionmaker(engine)
        app.state.write_sessionmaker = make_sessionmaker(engine, write=True)
        app.state.write_gate = WriteGate(settings.database_url)  # SQLite: one writer at a time, in turn
        app.state.loop_reader = LoopReader.create(engine, settings.database_url)
        if app.state.schema.problem is None and layout is not None:
            _sync_layout(app.state.write_sessionmaker, layout)
        # spawn, not fork: the server process holds threads and sockets a forked child must not inherit.
        # Each measurement process dies with the server, even when it is killed with SIGKILL (issue 13).
        app.state.measure_pool = ProcessPoolExecutor(settings.measure_workers, mp_context=get_context("spawn"),
                                                     initializer=die_with_parent)
        log.info("yarn-margin %s ready: database %s, layout %s (%d spindles), public read %s",
                 __version__, engine.url.render_as_string(hide_password=True), settings.layout,
                 len(layout.spindles) if layout else 0, settings.public_read)
        try:
            yield
        finally:
            app.state.measure_pool.shutdown(wait=False, cancel_futures=True)
            app.state.write_gate.close()
            await app.state.loop_reader.close()
            engine.dispose()

    # FastAPIOffline: /docs and /redoc load Swagger UI and ReDoc from the service itself, not from a CDN
    # (an edge box on the shop floor has no internet, and the page was blank there).
    app = FastAPIOffline(title="Yarn Margin", version=__version__, lifespan=lifespan,
                         description="How much yarn is left on every bobbin, measured with a binocular camera.")
    app.state.settings = settings
    app.state.layout = layout
    app.state.metrics = metrics.Metrics.create()
    app.state.measure_in_flight = 0
    app.state.schema = _SchemaGate(schema_problem, settings, layout)
    errors.install(app)
    for module in (health, spindles, predictions, machines, measurements, measure, dashboard, metrics, admin,
                   workers, ui):
        app.include_router(module.router)
    app.mount("/ui/static", StaticFiles(directory=ui.STATIC_DIR), name="ui-static")

    app.add_middleware(BodyGate)
    # The dashboard (the shop page's poll) is ~190 KB of JSON for 288 spindles, ~25 KB compressed: shop-floor
    # Wi-Fi carries a tenth. The MES margin read (~600 bytes) stays under the minimum and is never compressed.
    app.add_middleware(GZipMiddleware, minimum_size=GZIP_MIN_BYTES)
    app.add_middleware(_SchemaGuard, gate=app.state.schema)
    app.add_middleware(_RequestMetrics, metrics=app.state.metrics)
    return app


def _sync_layout(write_sessionmaker: sessionmaker[Session], layout: Layout) -> None:
    """The layout's machines and spindles into the database, in one write transaction."""
    with write_sessionmaker() as session:
        sync_layout(session, layout)
        session.commit()


class _SchemaGate:
    """Whether the schema is at head. Once it is, it stays so for this process (the service never
    downgrades); while it is not, it is checked again at most every RECHECK_S, and the layout is synced
    into the database the moment it is."""

    RECHECK_S = 5.0

    def __init__(self, problem: str | None, settings: ServiceSettings, layout: Layout | None) -> None:
        self.problem, self.settings, self.layout = problem, settings, layout
        self._checked_at = time.monotonic()

    def current(self, engine: Engine, write_sessionmaker: sessionmaker[Session]) -> str | None:
        if self.problem is None or time.monotonic() - self._checked_at < self.RECHECK_S:
            return self.problem
        self._checked_at = time.monotonic()
        try:
            check_at_head(engine, self.settings.database_url)
        except SchemaError as exc:
            self.problem = str(exc)
            return self.problem
        except Exception as exc:  # the database itself is unreachable: /health/ready reports that
            log.warning("schema check failed: %s: %s", type(exc).__name__, exc)
            return self.problem
        if self.layout is not None:
            _sync_layout(write_sessionmaker, self.layout)
        log.info("schema is at head now: serving")
        self.problem = None
        return None


class _SchemaGuard:
    """503 problem+json on every route but the health checks while the schema is behind (see create_app)."""

    OPEN = ("/health", "/health/ready")

    def __init__(self, app: Callable[..., Awaitable[None]], gate: _SchemaGate) -> None:
        self.app, self.gate = app, gate

    async def __call__(self, scope: dict[str, Any], receive: Callable[..., Any], send: Callable[..., Any]) -> None:
        if scope["type"] != "http" or self.gate.problem is None or scope["path"] in self.OPEN:
            await self.app(scope, receive, send)
            return
        state = scope["app"].state
        problem = self.gate.current(state.engine, state.write_sessionmaker)
        if problem is None:
            await self.app(scope, receive, send)
            return
        response = errors.problem_response(503, "Service unavailable", f"schema: {problem}", kind="schema-behind",
                                           headers={"Retry-After": "30"})
        await response(scope, receive, send)


class _RequestMetrics:
    """Counts requests and their latency by route template. A plain ASGI middleware: Starlette's
    BaseHTTPMiddleware costs a task and two memory streams per request, noticeable on the polled read."""

    def __init__(self, app: Callable[..., Awaitable[None]], metrics: metrics.Metrics) -> None:
        self.app, self.metrics = app, metrics

    async def __call__(self, scope: dict[str, Any], receive: Callable[..., Any], send: Callable[..., Any]) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = {"code": 500}

        async def send_wrapper(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route = scope.get("route")
            path = getattr(route, "path", "unmatched")
            self.metrics.requests.labels(scope["method"], path, str(status["code"])).inc()
            self.metrics.latency.labels(path).observe(time.perf_counter() - start)


class _LazyApp:
    """The ASGI callable uvicorn imports: builds the real app from the environment on first use (uvicorn's
    lifespan start-up). Settings or a layout that cannot start the service fail that start-up with their
    message, so uvicorn exits with it; they are never a 500 on every request."""

    def __init__(self) -> None:
        self._app: FastAPI | None = None

    async def __call__(self, scope: dict[str, Any], receive: Callable[..., Any], send: Callable[..., Any]) -> None:
        if self._app is None:
            try:
                self._app = create_app(refuse_old_schema=False)
            except (SettingsError, LayoutError, SchemaError, OSError) as exc:
                log.error("cannot start: %s", exc)
                if scope["type"] == "lifespan":
                    await receive()  # lifespan.startup
                    await send({"type": "lifespan.startup.failed", "message": f"cannot start: {exc}"})
                    return
                response = errors.problem_response(503, "Service unavailable", f"cannot start: {exc}",
                                                   kind="not-configured")
                await response(scope, receive, send)
                return
        await self._app(scope, receive, send)


app = _LazyApp()
