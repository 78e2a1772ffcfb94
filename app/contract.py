"""The one contract for a reading (issue 15), shared by the capture worker and the API.

What a measurement says of one package is declared once, in ``Reading``. ``MeasurementCreate`` is a reading
with where and when it was made; the worker builds its payload from it, ``POST /measure`` stores through
it, ``POST /measurements`` validates against it, and the database's columns follow its field list
(``app.db.models.READING_COLUMNS``, checked by tests/test_contract.py). Here too: the heartbeat, the
batch, the UTC time types, the bounded strings and the one rounding rule for what a sender reports.
Pure: pydantic and the vocabulary only.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Annotated, Any

from pydantic import AfterValidator, AwareDatetime, BaseModel, ConfigDict, Field, PlainSerializer, StringConstraints

from app.core.vocabulary import CameraState, CoreSource, Flag, Method, Shape, Source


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


def as_utc(value: datetime) -> datetime:
    """A stored time in UTC: SQLite returns naive datetimes for timezone columns; they were stored as UTC."""
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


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


class RadiusProfile(_Model):
    """A cone's radius along the visible package (mm): top, middle, bottom of the image, and its large end."""

    top: float = Field(gt=0, lt=1000)
    middle: float = Field(gt=0, lt=1000)
    bottom: float = Field(gt=0, lt=1000)
    large_end: float = Field(gt=0, lt=1000)


class Reading(_Model):
    """What a measurement says of one package: the fields the worker sends, ``POST /measure`` stores, the
    database keeps (``READING_COLUMNS``) and the history returns. Declared here only."""

    radius_mm: float = Field(gt=0, lt=1000)
    core_radius_mm: float | None = Field(default=None, gt=0, lt=1000)
    core_source: CoreSource | None = None
    margin_mm: float | None = Field(default=None, ge=-1000, lt=1000)
    uncertainty_mm: float = Field(ge=0, lt=1000)
    distance_mm: float | None = Field(default=None, gt=0, lt=100000)
    # A flag is a word of the vocabulary, never free text: an unknown or misspelled one is a 422 naming the
    # words allowed (a misspelled one used to pass, and the run-out model did not know to distrust it).
    flags: list[Flag] = Field(default_factory=list, max_length=len(Flag), description="words of the vocabulary only")
    method: Method = Method.GEOMETRIC
    shape: Shape | None = Field(
        default=None, description="package shape seen (issue 6); cone: radius_mm is the mid-height radius")
    half_angle_deg: float | None = Field(default=None, gt=-45, lt=45, description="cone half-angle")
    radius_profile_mm: RadiusProfile | None = None
    yarn_volume_cm3: float | None = Field(default=None, ge=0, lt=1e6)


READING_FIELDS = tuple(Reading.model_fields)
# The one rounding rule for what a sender reports: lengths to 0.1 micrometre (far below any uncertainty, so
# a retried or re-fused reading compares equal), distances and volumes to 0.01.
_DECIMALS = {"distance_mm": 2, "yarn_volume_cm3": 2}
MM_DECIMALS = 4


def rounded(name: str, value: Any) -> Any:
    """``value`` of reading field ``name`` under the rounding rule (dicts of lengths rounded through)."""
    places = _DECIMALS.get(name, MM_DECIMALS)
    if isinstance(value, float):
        return round(value, places)
    if isinstance(value, Mapping):
        return {k: round(v, places) for k, v in value.items()}
    return value


def reading_fields(measured: Mapping[str, Any] | object) -> dict[str, Any]:
    """The reading's fields of a measurement (a ``BobbinMeasurement.to_dict()``, or any object with the same
    attributes, such as the worker's fused reading), rounded by the one rule; a field it lacks is left out."""
    get = measured.get if isinstance(measured, Mapping) else (lambda k, d=None: getattr(measured, k, d))
    missing = object()
    return {name: rounded(name, value) for name in READING_FIELDS
            if (value := get(name, missing)) is not missing}


class MeasurementCreate(Reading):
    """A reading, with where and when it was made: one item of ``POST /measurements``."""

    client_id: ClientId = Field(description="unique per measurement; retries reuse it")
    spindle_id: Name
    measured_at: UtcInput
    source: Source = Source.PATROL
    camera_id: Name | None = None
    station: Name | None = None


class MeasurementPublic(MeasurementCreate):
    """A stored reading as ``GET /spindles/{id}/measurements`` returns it: what was sent, with the store's id
    and time of receipt, and the address of an ad-hoc reading's annotated picture."""

    model_config = ConfigDict(from_attributes=True)

    id: int
    measured_at: UtcTime  # as stored: SQLite gives it back without its zone (it was stored in UTC)
    received_at: UtcTime
    picture_url: str | None = Field(default=None, description="the annotated picture of an ad-hoc reading")


class MeasurementBatch(_Model):
    measurements: list[MeasurementCreate] = Field(min_length=1, max_length=1000)


COUNTER_MAX = 2**31 - 1  # the database's INTEGER: a larger count is a 422, never an overflow (a 500)


class WorkerHeartbeatCreate(_Model):
    """What the capture worker reports, on every change of camera state and otherwise every heartbeat."""

    last_frame_at: UtcInput | None = None
    camera_state: CameraState
    queue_length: int = Field(ge=0, le=100_000_000, description="measurements waiting in the worker's queue")
    last_station: Name | None = None
    errors: list[Note] = Field(default_factory=list, max_length=20, description="recent problems, newest last")
    started_at: UtcInput | None = Field(default=None, description="when the worker started (its counters' origin)")
    frames: int = Field(default=0, ge=0, le=COUNTER_MAX, description="good frames handed over since the start")
    skipped: dict[Annotated[str, Field(min_length=1, max_length=32, pattern=r"^[A-Za-z][A-Za-z0-9 _.-]*$")],
                  Annotated[int, Field(ge=0, le=COUNTER_MAX)]] = Field(
        default_factory=dict, max_length=16, description="frames skipped since the start, by reason")
    restarts: int = Field(default=0, ge=0, le=COUNTER_MAX, description="watchdog restarts since the start")
