"""The API's pydantic schemas: ``XCreate`` for what clients send, ``XPublic`` for what they get back."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Generic, Literal, TypeVar

from pydantic import AfterValidator, AwareDatetime, BaseModel, ConfigDict, Field, PlainSerializer, StringConstraints

T = TypeVar("T")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


def iso_utc(value: datetime | None) -> str | None:
    """ISO-8601 in UTC with a Z, for every time the API returns."""
    if value is None:
        return None
    if value.tzinfo is None:
        value = value.replace(tzinfo=UTC)
    return value.astimezone(UTC).isoformat().replace("+00:00", "Z")


# Every time the API returns: ISO-8601 in UTC with a Z.
UtcTime = Annotated[datetime, PlainSerializer(iso_utc, return_type=str)]


def iso_utc_second(value: datetime | None) -> str | None:
    """A forecast time to the second: its uncertainty is minutes, and microseconds in every one of 288
    spindles' predictions were 6 % of the dashboard."""
    return iso_utc(None if value is None else value.replace(microsecond=0))


# Every predicted time the API returns (run-out, its interval, low and critical, due times): to the second.
UtcPredicted = Annotated[datetime, PlainSerializer(iso_utc_second, return_type=str)]


def in_utc(value: datetime) -> datetime:
    """A time zone aware time, in UTC. The ends of the calendar with an offset (0001-01-01T00:00+14:00)
    have no UTC form: that is a ValueError, so the client gets a 422, not a 500 from the database layer."""
    try:
        return value.astimezone(UTC)
    except OverflowError:
        raise ValueError("has no UTC equivalent (outside years 1-9999 in UTC)") from None


# Every time a client sends: with a time zone, held in UTC.
UtcInput = Annotated[AwareDatetime, AfterValidator(in_utc)]


def no_nul(value: str) -> str:
    """Refuse U+0000: PostgreSQL cannot store it in text (a 500 from the driver), and no name or note needs it."""
    if "\x00" in value:
        raise ValueError("contains a NUL character (U+0000), which cannot be stored")
    return value


# Every string a client sends is bounded and NUL-free; these are the bounds (docs/mes-api.md).
ClientId = Annotated[str, StringConstraints(min_length=1, max_length=128), AfterValidator(no_nul)]
Name = Annotated[str, StringConstraints(min_length=1, max_length=64), AfterValidator(no_nul)]
Note = Annotated[str, StringConstraints(max_length=500), AfterValidator(no_nul)]
# A flag is a word of the pipeline's vocabulary (low_match_score, partial_occlusion, ...), never free text:
# bounded so that one reading's flags stay a few hundred bytes in every margin poll.
FLAG_PATTERN = r"^[a-z][a-z0-9_]*$"
Flag = Annotated[str, StringConstraints(min_length=1, max_length=48, pattern=FLAG_PATTERN)]


class RadiusProfile(_Model):
    """A cone's radius along the visible package (mm): top, middle, bottom of the image, and its large end."""

    top: float = Field(gt=0, lt=1000)
    middle: float = Field(gt=0, lt=1000)
    bottom: float = Field(gt=0, lt=1000)
    large_end: float = Field(gt=0, lt=1000)


class MeasurementCreate(_Model):
    client_id: ClientId = Field(description="unique per measurement; retries reuse it")
    spindle_id: Name
    measured_at: UtcInput
    radius_mm: float = Field(gt=0, lt=1000)
    core_radius_mm: float | None = Field(default=None, gt=0, lt=1000)
    core_source: Literal["measured", "given"] | None = None
    margin_mm: float | None = Field(default=None, ge=-1000, lt=1000)
    uncertainty_mm: float = Field(ge=0, lt=1000)
    distance_mm: float | None = Field(default=None, gt=0, lt=100000)
    flags: list[Flag] = Field(default_factory=list, max_length=32)
    method: Literal["geometric", "lsq", "monocular", "sgbm"] = "geometric"
    source: Literal["patrol", "adhoc"] = "patrol"
    camera_id: Name | None = None
    station: Name | None = None
    shape: Literal["cylinder", "cone", "unknown"] | None = Field(
        default=None, description="package shape seen (issue 6); cone: radius_mm is the mid-height radius")
    half_angle_deg: float | None = Field(default=None, gt=-45, lt=45, description="cone half-angle")
    radius_profile_mm: RadiusProfile | None = None
    yarn_volume_cm3: float | None = Field(default=None, ge=0, lt=1e6)


class MeasurementBatch(_Model):
    measurements: list[MeasurementCreate] = Field(min_length=1, max_length=1000)


class MeasurementPublic(BaseModel):
    id: int
    client_id: str
    spindle_id: str
    measured_at: UtcTime
    received_at: UtcTime
    radius_mm: float
    core_radius_mm: float | None
    core_source: str | None
    margin_mm: float | None
    uncertainty_mm: float
    distance_mm: float | None
    flags: list[str]
    method: str
    source: str
    camera_id: str | None
    station: str | None
    shape: str | None = None
    half_angle_deg: float | None = None
    radius_profile_mm: dict[str, float] | None = None
    picture_url: str | None = Field(default=None, description="the annotated picture of an ad-hoc reading")
    yarn_volume_cm3: float | None = None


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
    status: Literal["ok", "low", "critical", "empty", "stale", "unknown"]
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
    prediction_state: Literal["consuming", "stopped", "new_bobbin", "insufficient_data"] = "insufficient_data"
    predicted_empty_at: UtcPredicted | None = None
    predicted_empty_interval: list[UtcPredicted] | None = None  # [earliest, latest], 95 %


class PredictionPublic(BaseModel):
    spindle: str
    machine: str
    position: int
    state: Literal["consuming", "stopped", "new_bobbin", "insufficient_data"]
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

    state: Literal["running", "stopped"]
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


COUNTER_MAX = 2**31 - 1  # the database's INTEGER: a larger count is a 422, never an overflow (a 500)


class WorkerHeartbeatCreate(_Model):
    """What the capture worker reports, on every change of camera state and otherwise every heartbeat."""

    last_frame_at: UtcInput | None = None
    camera_state: Literal["starting", "running", "stalled", "failed", "ended", "stopped"]
    queue_length: int = Field(ge=0, le=100_000_000, description="measurements waiting in the worker's queue")
    last_station: Name | None = None
    errors: list[Note] = Field(default_factory=list, max_length=20,
                                                                description="recent problems, newest last")
    started_at: UtcInput | None = Field(default=None, description="when the worker started (its counters' origin)")
    frames: int = Field(default=0, ge=0, le=COUNTER_MAX, description="good frames handed over since the start")
    skipped: dict[Annotated[str, Field(min_length=1, max_length=32, pattern=r"^[A-Za-z][A-Za-z0-9 _.-]*$")],
                  Annotated[int, Field(ge=0, le=COUNTER_MAX)]] = Field(
        default_factory=dict, max_length=16, description="frames skipped since the start, by reason")
    restarts: int = Field(default=0, ge=0, le=COUNTER_MAX, description="watchdog restarts since the start")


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

