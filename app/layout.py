"""The shop layout: machines, their spindles and the bobbin types they run, from a validated YAML file.

Unknown keys are errors, and every error names its line:
``layout.yaml line 14: machines[2].spindles[0].position: Input should be less than or equal to 4``.
See ``app/examples/layout.yaml`` and ``docs/layout.md``.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from app.core.vocabulary import Shape
from app.core.yarn import BobbinSpec
from app.yamlfile import parse_yaml_model, read_text


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BobbinType(_Strict):
    core_radius_mm: float = Field(gt=0)
    full_radius_mm: float = Field(gt=0)
    package_height_mm: float = Field(gt=0)
    tex: float = Field(gt=0, description="yarn linear density, grams per 1000 m")
    density_g_cm3: float = Field(gt=0, le=2.0, description="package density")
    shape: Shape = Field(default=Shape.CYLINDER, description="cylinder or cone")

    @model_validator(mode="after")
    def _core_inside(self) -> BobbinType:
        if self.shape == Shape.UNKNOWN:
            raise ValueError("shape must be cylinder or cone: a bobbin type declares what it winds")
        if self.core_radius_mm >= self.full_radius_mm:
            raise ValueError("core_radius_mm must be smaller than full_radius_mm")
        return self


class Defaults(_Strict):
    bobbin_type: str | None = None
    low_pct: float = Field(default=25.0, gt=0, lt=100)
    critical_pct: float = Field(default=10.0, gt=0, lt=100)
    empty_margin_mm: float = Field(default=1.0, ge=0)


class SpindleSpec(_Strict):
    position: int = Field(ge=1, le=4, description="creel position, 1 = top")
    id: str | None = Field(default=None, min_length=1, max_length=64)
    bobbin_type: str | None = None
    low_pct: float | None = Field(default=None, gt=0, lt=100)
    critical_pct: float | None = Field(default=None, gt=0, lt=100)


class MachineSpec(_Strict):
    id: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    row: int = Field(ge=1, description="aisle row")
    column: int = Field(ge=1, description="position along the row, in walking order")
    spindles: list[SpindleSpec] = Field(min_length=1, max_length=4)


class LayoutFile(_Strict):
    defaults: Defaults = Defaults()
    bobbin_types: dict[str, BobbinType] = Field(min_length=1)
    machines: list[MachineSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _consistent(self) -> LayoutFile:
        machine_ids: set[str] = set()
        spindle_ids: set[str] = set()
        for mi, machine in enumerate(self.machines):
            if machine.id in machine_ids:
                raise ValueError(f"machines[{mi}]: machine id {machine.id!r} appears twice")
            machine_ids.add(machine.id)
            positions: set[int] = set()
            for si, spindle in enumerate(machine.spindles):
                where = f"machines[{mi}].spindles[{si}]"
                if spindle.position in positions:
                    raise ValueError(f"{where}: position {spindle.position} appears twice on {machine.id}")
                positions.add(spindle.position)
                sid = spindle.id or f"{machine.id}-{spindle.position}"
                if sid in spindle_ids:
                    raise ValueError(f"{where}: spindle id {sid!r} appears twice")
                spindle_ids.add(sid)
                type_name = spindle.bobbin_type or self.defaults.bobbin_type
                if type_name is None:
                    raise ValueError(f"{where}: no bobbin_type and no defaults.bobbin_type")
                if type_name not in self.bobbin_types:
                    raise ValueError(f"{where}: unknown bobbin_type {type_name!r}")
        return self


class Spindle(_Strict):
    """A spindle as the service uses it: every default resolved."""

    id: str
    machine_id: str
    position: int
    row: int
    column: int
    bobbin_type: str
    shape: str
    spec: BobbinSpec


class Layout(_Strict):
    machines: list[MachineSpec]
    spindles: dict[str, Spindle]

    def machine(self, machine_id: str) -> MachineSpec | None:
        return next((m for m in self.machines if m.id == machine_id), None)

    def spindles_of(self, machine_id: str) -> list[str]:
        """The ids of a machine's spindles, in layout order."""
        return [sid for sid, sp in self.spindles.items() if sp.machine_id == machine_id]

    @classmethod
    def from_file_model(cls, f: LayoutFile) -> Layout:
        spindles: dict[str, Spindle] = {}
        for m in f.machines:
            for s in m.spindles:
                type_name = s.bobbin_type or f.defaults.bobbin_type
                assert type_name is not None
                bt = f.bobbin_types[type_name]
                sid = s.id or f"{m.id}-{s.position}"
                spec = BobbinSpec(
                    core_radius_mm=bt.core_radius_mm, full_radius_mm=bt.full_radius_mm,
                    package_height_mm=bt.package_height_mm, tex=bt.tex, density_g_cm3=bt.density_g_cm3,
                    low_pct=s.low_pct if s.low_pct is not None else f.defaults.low_pct,
                    critical_pct=s.critical_pct if s.critical_pct is not None else f.defaults.critical_pct,
                    empty_margin_mm=f.defaults.empty_margin_mm,
                )
                spindles[sid] = Spindle(id=sid, machine_id=m.id, position=s.position, row=m.row, column=m.column,
                                        bobbin_type=type_name, shape=bt.shape, spec=spec)
        return cls(machines=list(f.machines), spindles=spindles)


class LayoutError(Exception):
    """The layout file is unreadable or invalid; the message names the file and line."""


def parse_layout(text: str, name: str = "layout") -> Layout:
    model = parse_yaml_model(text, LayoutFile, name, LayoutError, "with bobbin_types and machines")
    return Layout.from_file_model(model)


def load_layout(path: str | Path) -> Layout:
    path = Path(path)
    return parse_layout(read_text(path, LayoutError, "layout"), name=str(path))
