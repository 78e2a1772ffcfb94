"""Machines and their spindles."""

from __future__ import annotations

from datetime import UTC, datetime

from fastapi import APIRouter

from app.api.deps import LayoutDep, Reader, SessionDep, SettingsDep, Writer, refuse_clock_ahead
from app.api.errors import Problem, problem_responses
from app.contract import as_utc
from app.core.views import margin_view
from app.core.vocabulary import MachineRun
from app.layout import Layout, MachineSpec
from app.schemas import MachineDetail, MachinePublic, MachineStateCreate, MachineStatePublic
from app.store import forecasts, record_machine_state, states

router = APIRouter(tags=["machines"], responses=problem_responses(400, 401, 403, 404, 413, 422, 503))


def _require_machine(layout: Layout, machine_id: str) -> MachineSpec:
    """The layout's machine, or a 404 naming it."""
    machine = layout.machine(machine_id)
    if machine is None:
        raise Problem(404, "Not found", f"unknown machine {machine_id!r}", field="machine_id", kind="unknown-machine")
    return machine


@router.get("/machines", response_model=list[MachinePublic])
def list_machines(layout: LayoutDep, _caller: Reader) -> list[MachinePublic]:
    return [MachinePublic(id=m.id, row=m.row, column=m.column, spindles=layout.spindles_of(m.id))
            for m in layout.machines]


@router.put("/machines/{machine_id}/state", response_model=MachineStatePublic)
def put_state(machine_id: str, body: MachineStateCreate, layout: LayoutDep, session: SessionDep,
              settings: SettingsDep, _caller: Writer) -> MachineStatePublic:
    """The MES reports the loom running or stopped (docs/mes-api.md). While it stands, its spindles'
    forecasts hold still (state ``stopped``, the run-out if it restarts now); when it runs again, the time it
    stood is not counted as drawing yarn. A time more than YARN_MAX_CLOCK_AHEAD_S ahead is a 422."""
    _require_machine(layout, machine_id)
    now = datetime.now(UTC)
    refuse_clock_ahead(settings, now, [("since", body.since)])
    row = record_machine_state(session, layout, machine_id, body.state == MachineRun.RUNNING, body.since or now, now)
    return MachineStatePublic(machine=machine_id, state=row.state, since=as_utc(row.since),
                              reported_at=as_utc(row.reported_at))


@router.get("/machines/{machine_id}", response_model=MachineDetail)
def get_machine(machine_id: str, layout: LayoutDep, session: SessionDep, settings: SettingsDep,
                _caller: Reader) -> MachineDetail:
    machine = _require_machine(layout, machine_id)
    ids = layout.spindles_of(machine_id)
    found, models = states(session, ids), forecasts(session, ids)
    now = datetime.now(UTC)
    views = [margin_view(layout, sid, found.get(sid), now, settings.stale_after_s, models.get(sid)) for sid in ids]
    return MachineDetail(id=machine.id, row=machine.row, column=machine.column, spindles=views)
