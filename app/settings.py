"""Settings, one object per deployable: ``ServiceSettings`` for the API (``yarn-margin serve``, ``db``) and
``WorkerSettings`` for the capture worker (``yarn-margin worker``). Both read environment variables
prefixed ``YARN_`` and an optional settings file (``YARN_SETTINGS_FILE``, .env format) that may hold the
settings of both; environment variables win.

Every setting is documented in ``docs/settings.md``; a bad value stops the command at start with a
message that names the setting. The CLI builds the objects and passes them in; nothing writes
``os.environ`` (issue 15): a worker that ``serve`` starts gets its settings in its own environment.
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Self

from dotenv import dotenv_values
from pydantic import BaseModel, Field, ValidationError, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

ROLES = ("reader", "writer", "admin")  # each may do what the one before it may
_KEY_ENTRY = re.compile(r"^(reader|writer|admin):([0-9a-f]{64})$")
PREFIX = "YARN_"


class ApiKey(BaseModel):
    role: Literal["reader", "writer", "admin"]
    sha256: str


def hash_key(key: str) -> str:
    return hashlib.sha256(key.encode("utf-8")).hexdigest()


class SettingsError(Exception):
    """Settings that cannot start the command; the message names each bad setting."""


def _existing_file(value: Path | None) -> Path | None:
    if value is not None and not value.is_file():
        raise ValueError(f"file not found: {value}")
    return value


class _YarnSettings(BaseSettings):
    # "ignore": one settings file may hold both deployables' settings, so each object skips the other's;
    # a name that is no one's setting is refused by ``load`` (``_refuse_unknown_names``).
    model_config = SettingsConfigDict(env_prefix=PREFIX, extra="ignore", env_file=None)

    layout: Path | None = Field(default=None, description="shop layout YAML (machines, spindles, bobbin types)")

    _check_layout = field_validator("layout")(_existing_file)

    @classmethod
    def load(cls, **overrides: Any) -> Self:
        """The settings from the environment (and ``YARN_SETTINGS_FILE`` if set), with ``overrides`` on top
        (what the CLI decides, such as the demo's layout)."""
        unknown = set(overrides) - set(cls.model_fields)
        if unknown:  # a caller's mistake, not the user's: extra="ignore" would drop it silently
            raise TypeError(f"{cls.__name__} has no setting {', '.join(sorted(unknown))}")
        env_file = os.environ.get(PREFIX + "SETTINGS_FILE")
        try:
            if env_file:
                path = Path(env_file)
                if not path.is_file():
                    raise SettingsError(f"{PREFIX}SETTINGS_FILE: file not found: {env_file}")
                _refuse_unknown_names(path)
                return cls(_env_file=path, **overrides)  # type: ignore[call-arg]
            return cls(**overrides)
        except ValidationError as exc:
            problems = []
            for err in exc.errors():
                name = PREFIX + "_".join(str(p) for p in err["loc"][:1]).upper()
                problems.append(f"{name}: {err['msg']}")
            raise SettingsError("invalid settings: " + "; ".join(problems)) from None

    def given(self) -> frozenset[str]:
        """The settings the environment or the settings file set (the rest are defaults)."""
        return frozenset(self.model_fields_set)


class ServiceSettings(_YarnSettings):
    """The API's settings (``yarn-margin serve``, ``yarn-margin db``, plain ``uvicorn app.main:app``)."""

    database_url: str = Field(
        default="sqlite:///./data/yarn-margin.db",
        description="SQLAlchemy URL: sqlite:///path.db (embedded default) or postgresql+psycopg://user@host/db",
    )
    calibration: Path | None = Field(default=None, description="camera calibration YAML used by POST /measure")
    api_keys: Annotated[list[ApiKey], NoDecode] = Field(
        default_factory=list, description="comma-separated role:sha256-hex entries (yarn-margin keys new)"
    )
    public_read: bool = Field(default=False, description="GET endpoints answer without a key")
    stale_after_s: float = Field(default=4 * 3600.0, gt=0, description="a measurement older than this is stale")
    auto_upgrade: bool = Field(default=False, description="upgrade the database schema at start instead of refusing")
    max_upload_bytes: int = Field(default=25 * 1024 * 1024, gt=0, description="upload size limit of POST /measure")
    max_body_bytes: int = Field(default=4 * 1024 * 1024, gt=0,
                                description="size limit of a JSON request body (a batch of 1000 readings is ~0.6 MB)")
    max_upload_pixels: int = Field(default=40_000_000, gt=0, description="pixel limit per uploaded image")
    measure_workers: int = Field(default=1, ge=1, le=16, description="processes that run POST /measure")
    measure_queue: int = Field(default=2, ge=1, description="POST /measure requests in flight before 503")
    safety_lead_s: float = Field(default=900.0, ge=0, le=86400,
                                 description="a replacement is due this long before run-out")
    group_window_s: float = Field(
        default=1800.0, ge=0, le=86400, description="bobbins on one machine due within this window are one visit"
    )
    max_clock_ahead_s: float = Field(
        default=300.0, gt=0, le=86400,
        description="a measurement or heartbeat stamped further than this ahead of the server clock is refused",
    )
    worker_frame_max_age_s: float = Field(
        default=60.0, gt=0, description="/health/ready fails when the worker's last frame is older than this"
    )
    picture_max_bytes: int = Field(
        default=1_000_000, ge=20_000, le=20_000_000,
        description="an ad-hoc measurement's annotated picture is re-encoded smaller until it fits in this",
    )
    pictures_kept: int = Field(
        default=500, ge=0, le=100_000,
        description="annotated pictures kept for ad-hoc readings stored under a spindle; the oldest go first",
    )
    ui_poll_s: float = Field(default=5.0, ge=0.5, le=300, description="how often the shop page asks for news")

    _check_calibration = field_validator("calibration")(_existing_file)

    @field_validator("api_keys", mode="before")
    @classmethod
    def _parse_keys(cls, value: object) -> object:
        if isinstance(value, str):
            entries = [e.strip() for e in value.split(",") if e.strip()]
            keys = []
            for entry in entries:
                m = _KEY_ENTRY.match(entry)
                if m is None:
                    raise ValueError(
                        "each entry must be role:sha256-hex with role reader, writer or admin and 64 hex digits "
                        "(make one with `yarn-margin keys new --role writer`)"
                    )
                keys.append({"role": m.group(1), "sha256": m.group(2)})
            return keys
        return value

    @field_validator("database_url")
    @classmethod
    def _known_database(cls, value: str) -> str:
        if not value.startswith(("sqlite:", "postgresql")):
            raise ValueError("must be a sqlite:/// or postgresql+psycopg:// URL")
        return value


class WorkerSettings(_YarnSettings):
    """The capture worker's settings (``yarn-margin worker``, and the worker ``serve`` starts beside the API).
    ``layout``, when set, is used to check that every spindle of the patrol plan exists."""

    patrol: Path | None = Field(default=None, description="patrol plan YAML; `serve` then runs the worker too")
    api_url: str = Field(default="http://127.0.0.1:8000", pattern=r"^https?://",
                         description="where `yarn-margin worker` posts measurements and heartbeats")
    worker_key: str | None = Field(default=None, min_length=16, description="the worker's writer API key")
    worker_id: str | None = Field(default=None, max_length=64, pattern=r"^[A-Za-z0-9_.:-]+$",
                                  description="the worker's name in heartbeats and client ids (default: host name)")
    queue_path: Path = Field(default=Path("data/worker-queue.db"),
                             description="the worker's durable outbound queue (SQLite file)")
    measure_processes: int = Field(default_factory=lambda: min(os.cpu_count() or 1, 4), ge=1, le=16,
                                   description="processes measuring frames side by side; 1: in the worker's own")

    _check_patrol = field_validator("patrol")(_existing_file)

    def environment(self) -> dict[str, str]:
        """These settings as the ``YARN_`` variables of a child process's environment (the worker that
        ``serve`` starts): the child reads exactly what this process validated."""
        values = self.model_dump(exclude_none=True)
        return {PREFIX + name.upper(): str(value) for name, value in values.items()}


_ALL_NAMES = frozenset({"settings_file", *ServiceSettings.model_fields, *WorkerSettings.model_fields})


def _refuse_unknown_names(path: Path) -> None:
    """A ``YARN_`` name in the settings file that is no deployable's setting is a typo: say so, with its line,
    rather than run on a default the file meant to change."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SettingsError(f"{PREFIX}SETTINGS_FILE: cannot read {path}: {exc}") from None
    for name in dotenv_values(path):
        if name.upper().startswith(PREFIX) and name[len(PREFIX):].lower() not in _ALL_NAMES:
            line = next((i for i, text in enumerate(lines, 1) if text.lstrip().removeprefix("export ")
                         .lstrip().startswith(name)), None)
            where = f"{path}" + (f", line {line}" if line else "")
            raise SettingsError(f"{name} ({where}): not a setting (docs/settings.md lists them)")
