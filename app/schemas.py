"""The API's pydantic schemas: ``XCreate`` for what clients send, ``XPublic`` for what they get back."""

from __future__ import annotations

from typing import Generic, Literal, TypeVar

from pydantic import BaseModel, Field

from app.contract import ClientId, Name, Note, UtcInput, UtcPredicted, UtcTime, _Model
from app.core.vocabulary import MachineRun, PredictionState, Status

T = TypeVar("T")


class StoredItem(BaseModel):
    client_id: str
    id: int
    created: bool  # False: this client_id was stored before, nothing was added


class BatchResult(BaseModel):
    stored: int
    duplicates: int
    items: list[StoredItem]


class MarginPublic(BaseModel):
    """The MES contract: ``GET /spindles/{id}/margin`` (docs/mes-api.md)."""

    spindle: str
    machine: str
    position: int
    status: Status
    radius_mm: float | None
    core_radius_mm: float | None
    margin_mm: float | None
    margin_pct: float | None
    remaining_mass_g: float | None
    remaining_length_m: float | None
    uncertainty_mm: float | None
    measured_at: UtcTime | None
    age_s: float | None
    method: str | None
    source: str | None
    flags: list[str]
    shape: str | None = None  # cylinder | cone | unknown, as last measured; radius_mm is mid-height for a cone
    half_angle_deg: float | None = None
    prediction_state: PredictionState = PredictionState.INSUFFICIENT_DATA
    predicted_empty_at: UtcPredicted | None = None
    predicted_empty_interval: list[UtcPredicted] | None = None  # [earliest, latest], 95 %


class PredictionPublic(BaseModel):
    spindle: str
    machine: str
    position: int
    state: PredictionState
    margin_mm: float | None
    rate_mm2_per_h: float | None
    rate_g_per_h: float | None
    rate_m_per_min: float | None
    predicted_empty_at: UtcPredicted | None
    predicted_empty_interval: list[UtcPredicted] | None
    low_at: UtcPredicted | None
    critical_at: UtcPredicted | None
    readings: int
    bobbin_changes: int
    outliers: int


class JobPublic(BaseModel):
    spindle: str
    predicted_empty_at: UtcPredicted
    due_at: UtcPredicted


class VisitPublic(BaseModel):
    machine: str
    row: int
    column: int
    due_at: UtcPredicted
    machine_stops_at: UtcPredicted
    jobs: list[JobPublic]


class SchedulePublic(BaseModel):
    generated_at: UtcTime
    horizon_s: float
    visits: list[VisitPublic]


class Page(BaseModel, Generic[T]):
    items: list[T]
    total: int
    offset: int
    limit: int


class MachinePublic(BaseModel):
    id: str
    row: int
    column: int
    spindles: list[str]


class MachineDetail(BaseModel):
    id: str
    row: int
    column: int
    spindles: list[MarginPublic]


class ReplacementCreate(_Model):
    replaced_at: UtcInput | None = Field(default=None, description="default: now")
    operator: Name | None = None
    note: Note | None = None
    client_id: ClientId | None = None


class MachineStateCreate(_Model):
    """What the MES says of a loom: running or stopped, since when (default: now)."""

    state: MachineRun
    since: UtcInput | None = Field(default=None, description="default: now")


class MachineStatePublic(BaseModel):
    machine: str
    state: str
    since: UtcTime
    reported_at: UtcTime


class ChangePublic(BaseModel):
    """A bobbin change: detected in the readings (with the evidence) or posted by an operator."""

    changed_at: UtcTime
    source: Literal["detected", "operator"]
    detected_at: UtcTime | None = None
    evidence: dict[str, object] | None = None
    operator: str | None = None
    note: str | None = None


class ReplacementPublic(BaseModel):
    id: int
    spindle_id: str
    replaced_at: UtcTime
    operator: str | None
    note: str | None
    created: bool


class WorkerPublic(BaseModel):
    worker_id: str
    reported_at: UtcTime
    last_frame_at: UtcTime | None
    camera_state: str
    queue_length: int
    last_station: str | None
    errors: list[str]
    started_at: UtcTime | None = None
    frames: int = 0
    skipped: dict[str, int] = Field(default_factory=dict)
    restarts: int = 0
    camera_problem: str | None = Field(default=None, description="what /health/ready says of this worker's camera")


class DashboardMachine(BaseModel):
    id: str
    row: int
    column: int
    spindles: list[MarginPublic]


class DashboardPublic(BaseModel):
    generated_at: UtcTime
    counts: dict[str, int]
    attention: list[MarginPublic]
    machines: list[DashboardMachine]
    last_measurement_at: UtcTime | None
    workers: list[WorkerPublic]
    plan: list[VisitPublic] = []  # the replacement visits of the next 4 hours, in walking order
    at_risk: list[PredictionPublic] = []  # spindles predicted to run out in the next 4 hours, soonest first

