"""The pages for people (issue 16): the shop floor, a spindle's chart, and the ad-hoc measurement form.

The pages are shells that hold no shop data: their scripts read the JSON API (``/dashboard``,
``/spindles/...``) with the key the operator gives, so the pages follow exactly the API's key rules
(YARN_PUBLIC_READ, roles) with no second way in. Everything is served by the service itself: no CDN, no
internet. Content-Security-Policy allows this origin only (and ``data:``/``blob:`` images for pictures).
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse, Response
from fastapi.templating import Jinja2Templates

from app import __version__
from app.api.deps import LayoutDep, require_spindle

UI_DIR = Path(__file__).resolve().parents[2] / "ui"
STATIC_DIR = UI_DIR / "static"
templates = Jinja2Templates(directory=str(UI_DIR / "templates"))

router = APIRouter(include_in_schema=False)

SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data: blob:; style-src 'self'; "
                               "script-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'self'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}


def _page(request: Request, name: str, **context: object) -> Response:
    settings = request.app.state.settings
    return templates.TemplateResponse(request, name, {"version": __version__, "poll_s": settings.ui_poll_s,
                                                      **context}, headers=SECURITY_HEADERS)


@router.get("/")
async def root() -> RedirectResponse:
    return RedirectResponse("/ui", status_code=307)


@router.get("/favicon.ico")
async def favicon() -> FileResponse:
    """Browsers ask for it on every page, whatever the page says; a 404 there is noise in every console."""
    return FileResponse(STATIC_DIR / "favicon.svg", media_type="image/svg+xml",
                        headers={"Cache-Control": "max-age=86400"})


@router.get("/ui", response_class=HTMLResponse)
async def shop(request: Request) -> Response:
    """The shop floor: every creel position coloured and labelled by status, the plan, the cameras."""
    return _page(request, "shop.html")


@router.get("/ui/spindles/{spindle_id}", response_class=HTMLResponse)
async def spindle(request: Request, spindle_id: str, layout: LayoutDep) -> Response:
    """One spindle: its radius over time with the forecast, its margin, changes and pictures."""
    require_spindle(layout, spindle_id)
    return _page(request, "spindle.html", spindle_id=spindle_id)


@router.get("/ui/measure", response_class=HTMLResponse)
async def measure_form(request: Request) -> Response:
    """Upload a frame or a pair; see the reading and the picture of what was measured."""
    return _page(request, "measure.html")
