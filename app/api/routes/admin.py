"""Administration: reload the shop layout without a restart."""

from __future__ import annotations

from fastapi import APIRouter, Request

from app.api.deps import Admin, SessionDep, SettingsDep
from app.api.errors import Problem, problem_responses
from app.layout import LayoutError, load_layout
from app.store import sync_layout

router = APIRouter(tags=["admin"], responses=problem_responses(401, 403, 422, 503))


@router.post("/admin/layout/reload")
def reload_layout(request: Request, settings: SettingsDep, session: SessionDep, _caller: Admin) -> dict[str, object]:
    """Re-read YARN_LAYOUT. An invalid file changes nothing and says which line is wrong (422)."""
    if settings.layout is None:
        raise Problem(409, "Conflict", "no layout file is configured (YARN_LAYOUT)", kind="no-layout")
    try:
        layout = load_layout(settings.layout)
    except LayoutError as exc:
        raise Problem(422, "Invalid layout", str(exc), field="layout", kind="invalid-layout") from None
    sync_layout(session, layout)  # a write session through the write gate, as every write (deps.get_session)
    session.commit()
    request.app.state.layout = layout
    return {"machines": len(layout.machines), "spindles": len(layout.spindles)}
