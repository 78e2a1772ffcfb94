"""Machines and their spindles."""

from __future__ import annotations

from datetime import UTC, datetime

from fastapi import APIRouter

from app.api.deps import LayoutDep, Reader, SessionDep, SettingsDep
from app.api.errors import Problem, problem_responses
from app.schemas import MachineDetail, MachinePublic
from app.store import forecasts, margin_view, states

router = APIRouter(tags=["machines"], responses=problem_responses(401, 404, 422, 503))


def _spindle_ids(layout: LayoutDep, machine_id: str) -> list[str]:
    return [sid for sid, sp in layout.spindles.items() if sp.machine_id == machine_id]


@router.get("/machines", response_model=list[MachinePublic])
def list_machines(layout: LayoutDep, _caller: Reader) -> list[MachinePublic]:
    return [MachinePublic(id=m.id, row=m.row, column=m.column, spindles=_spindle_ids(layout, m.id))
            for m in layout.machines]


@router.get("/machines/{machine_id}", response_model=MachineDetail)
def get_machine(machine_id: str, layout: LayoutDep, session: SessionDep, settings: SettingsDep,
                _caller: Reader) -> MachineDetail:
    machine = next((m for m in layout.machines if m.id == machine_id), None)
    if machine is None:
        raise Problem(404, "Not found", f"unknown machine {machine_id!r}", field="machine_id", kind="unknown-machine")
    ids = _spindle_ids(layout, machine_id)
    found, models = states(session, ids), forecasts(session, ids)
    now = datetime.now(UTC)
    views = [margin_view(layout, sid, found.get(sid), now, settings.stale_after_s, models.get(sid)) for sid in ids]
    return MachineDetail(id=machine.id, row=machine.row, column=machine.column, spindles=views)
