"""Pure rules of the service: settings, the layout file, remaining yarn and status."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from app.core.yarn import BobbinSpec, Status, margin_pct, remaining_length_m, remaining_mass_g, status_of
from app.layout import LayoutError, load_layout, parse_layout
from app.settings import ServiceSettings, SettingsError, WorkerSettings, hash_key
from tests.conftest import ROOT

SPEC = BobbinSpec(core_radius_mm=20, full_radius_mm=100, package_height_mm=150, tex=20, density_g_cm3=0.5,
                  low_pct=25, critical_pct=10)


def test_remaining_yarn_formula() -> None:
    mass = remaining_mass_g(60, 20, SPEC)
    assert mass == pytest.approx(0.5 * math.pi * (3600 - 400) * 150 / 1000)
    assert remaining_length_m(mass, SPEC) == pytest.approx(mass / 20 * 1000)
    assert margin_pct(100, 20, SPEC) == 100 and margin_pct(20, 20, SPEC) == 0
    assert remaining_mass_g(10, 20, SPEC) == 0.0  # never negative


def test_a_cone_holds_more_than_the_cylinder_of_its_mid_radius() -> None:
    """One yarn-left model (issue 15): the MES view's mass of a cone is its frustum, as the stored volume is:
    pi h (R_mid^2 + dR^2 / 12 - r^2) with dR the difference of the end radii."""
    rise = 150 * math.tan(math.radians(5.0))  # end radii differ by this over the package height
    cone = remaining_mass_g(60, 20, SPEC, half_angle_deg=5.0)
    assert cone == pytest.approx(0.5 * math.pi * 150 * (3600 + rise**2 / 12 - 400) / 1000)
    assert cone - remaining_mass_g(60, 20, SPEC) == pytest.approx(0.5 * math.pi * 150 * rise**2 / 12 / 1000)
    assert remaining_mass_g(60, 20, SPEC, half_angle_deg=-5.0) == pytest.approx(cone), "either end larger"


@pytest.mark.parametrize(("radius", "age", "expected"), [
    (100, 10, Status.OK), (50, 10, Status.LOW), (35, 10, Status.CRITICAL), (20.5, 10, Status.EMPTY),
    (100, 99999, Status.STALE), (None, None, Status.UNKNOWN),
])
def test_status(radius, age, expected) -> None:
    margin = None if radius is None else radius - 20
    pct = None if radius is None else margin_pct(radius, 20, SPEC)
    assert status_of(margin, pct, age, SPEC, stale_after_s=3600) == expected


def test_example_layout_loads() -> None:
    layout = load_layout(ROOT / "app" / "examples" / "layout.yaml")
    assert len(layout.machines) == 72 and len(layout.spindles) == 288
    sp = layout.spindles["L06-12-4"]
    assert sp.bobbin_type == "polyester-150d" and sp.position == 4 and sp.row == 6


@pytest.mark.parametrize(("text", "message"), [
    ("machines: [", "not valid YAML"),
    ("- a\n- b\n", "must be a YAML mapping"),
    ("bobbin_types: {a: {core_radius_mm: 19, full_radius_mm: 100, package_height_mm: 150, tex: 20, "
     "density_g_cm3: 0.5}}\nmachines:\n  - id: M1\n    row: 1\n    column: 1\n    spindels: []\n",
     "line 6: machines[0].spindels: Extra inputs are not permitted"),
    ("bobbin_types: {a: {core_radius_mm: 19, full_radius_mm: 100, package_height_mm: 150, tex: 20, "
     "density_g_cm3: 0.5}}\nmachines:\n  - id: M1\n    row: 1\n    column: 1\n    spindles:\n"
     "      - {position: 5, bobbin_type: a}\n", "line 7: machines[0].spindles[0].position"),
    ("bobbin_types: {a: {core_radius_mm: 19, full_radius_mm: 100, package_height_mm: 150, tex: 20, "
     "density_g_cm3: 0.5}}\nmachines:\n  - {id: M1, row: 1, column: 1, spindles: [{position: 1}]}\n",
     "no bobbin_type and no defaults.bobbin_type"),
    ("bobbin_types: {a: {core_radius_mm: 19, full_radius_mm: 100, package_height_mm: 150, tex: 20, "
     "density_g_cm3: 0.5}}\nmachines:\n  - {id: M1, row: 1, column: 1, spindles: [{position: 1, bobbin_type: a}]}\n"
     "  - {id: M1, row: 1, column: 2, spindles: [{position: 1, bobbin_type: a}]}\n", "appears twice"),
])
def test_layout_errors_name_the_line(text: str, message: str) -> None:
    with pytest.raises(LayoutError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_layout(text, "shop.yaml")


def test_settings_messages_name_the_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("YARN_DATABASE_URL", "YARN_API_KEYS", "YARN_LAYOUT", "YARN_SETTINGS_FILE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("YARN_API_KEYS", "writer:nothex")
    with pytest.raises(SettingsError, match="YARN_API_KEYS"):
        ServiceSettings.load()
    monkeypatch.setenv("YARN_API_KEYS", f"writer:{hash_key('k')}, admin:{hash_key('a')}")
    monkeypatch.setenv("YARN_STALE_AFTER_S", "-1")
    with pytest.raises(SettingsError, match="YARN_STALE_AFTER_S"):
        ServiceSettings.load()
    monkeypatch.delenv("YARN_STALE_AFTER_S")
    monkeypatch.setenv("YARN_LAYOUT", "/no/such/layout.yaml")
    with pytest.raises(SettingsError, match=r"YARN_LAYOUT: .*file not found"):
        ServiceSettings.load()
    monkeypatch.delenv("YARN_LAYOUT")
    settings = ServiceSettings.load()
    assert [k.role for k in settings.api_keys] == ["writer", "admin"]


def test_each_deployable_has_its_own_settings(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Issue 15: the service and the worker read separate objects; one settings file may hold both, and a
    name in it that is no one's setting is refused with its line (a typo would otherwise run on a default)."""
    for name in ("YARN_SETTINGS_FILE", "YARN_WORKER_KEY", "YARN_PUBLIC_READ", "YARN_DATABASE_URL"):
        monkeypatch.delenv(name, raising=False)
    service, worker = set(ServiceSettings.model_fields), set(WorkerSettings.model_fields)
    assert service & worker == {"layout"}, "only the layout is both the service's and the worker's"
    assert {"database_url", "api_keys"} <= service and {"worker_key", "queue_path", "patrol"} <= worker
    file = tmp_path / "yarn.env"
    file.write_text("# both deployables\nYARN_PUBLIC_READ=true\nYARN_WORKER_KEY=0123456789abcdef0123\n")
    monkeypatch.setenv("YARN_SETTINGS_FILE", str(file))
    assert ServiceSettings.load().public_read is True
    assert WorkerSettings.load().worker_key == "0123456789abcdef0123"
    monkeypatch.setenv("YARN_PUBLIC_READ", "false")  # the environment wins over the file
    assert ServiceSettings.load().public_read is False and ServiceSettings.load().given() == {"public_read"}
    file.write_text("YARN_PUBLIC_READ=true\n\nYARN_WORKR_KEY=0123456789abcdef0123\n")
    for settings in (ServiceSettings, WorkerSettings):
        with pytest.raises(SettingsError, match=r"YARN_WORKR_KEY \(.*yarn.env, line 3\): not a setting"):
            settings.load()
    monkeypatch.setenv("YARN_SETTINGS_FILE", str(tmp_path / "missing.env"))
    with pytest.raises(SettingsError, match="YARN_SETTINGS_FILE: file not found"):
        WorkerSettings.load()
    monkeypatch.delenv("YARN_SETTINGS_FILE")
    with pytest.raises(TypeError, match="no setting worker_key"):  # a caller's typo is not dropped silently
        ServiceSettings.load(worker_key="0123456789abcdef0123")
    handed = WorkerSettings.load(worker_key="0123456789abcdef0123", worker_id="robot-2")
    env = handed.environment()
    assert env["YARN_WORKER_KEY"] == "0123456789abcdef0123" and env["YARN_WORKER_ID"] == "robot-2"
    for name, value in env.items():  # what a child process reads back is what this process validated
        monkeypatch.setenv(name, value)
    assert WorkerSettings.load() == handed


def test_every_setting_is_documented_for_its_deployable() -> None:
    rows = {}
    for line in (ROOT / "docs" / "settings.md").read_text().splitlines():
        if line.startswith("| `YARN_"):
            cells = [c.strip() for c in line.split("|")[1:-1]]
            rows[cells[0].strip("`")] = set(cells[1].replace(" ", "").split(","))
    for settings, tag in ((ServiceSettings, "S"), (WorkerSettings, "W")):
        for name in settings.model_fields:
            assert tag in rows.get("YARN_" + name.upper(), set()), f"YARN_{name.upper()} ({tag}) in docs/settings.md"
    documented = {n for n in rows if n != "YARN_SETTINGS_FILE"}
    assert documented == {"YARN_" + n.upper() for n in (*ServiceSettings.model_fields, *WorkerSettings.model_fields)}


def test_shape_mismatch_rule() -> None:
    from app.core.yarn import shape_flags

    assert shape_flags("cone", "cylinder") == ["shape_mismatch"]
    assert shape_flags("cylinder", "cone") == ["shape_mismatch"]
    assert shape_flags("cone", "cone") == [] and shape_flags("cylinder", "cylinder") == []
    assert shape_flags("unknown", "cone") == []  # already shape_inconsistent; no second opinion
    assert shape_flags(None, "cone") == []  # an older client that sends no shape


def test_clock_ahead_rule() -> None:
    from datetime import UTC, datetime, timedelta

    from app.core.yarn import ahead_of_clock

    now = datetime(2026, 12, 13, 8, 0, tzinfo=UTC)
    stamps = [now - timedelta(days=1), now, now + timedelta(seconds=300), now + timedelta(seconds=301),
              now + timedelta(hours=1)]
    assert ahead_of_clock(stamps, now, 300.0) == [3, 4]  # the allowance itself is still accepted
    assert ahead_of_clock([], now, 300.0) == []


# -- the camera health rule (app/core/camera_health.py, issue 13) -----------------------------------------

def _report(state: str = "running", frame_s: float | None = 1.0, started_s: float | None = 600.0):
    from datetime import UTC, datetime, timedelta

    from app.core.camera_health import CameraReport

    now = datetime(2026, 12, 15, 12, 0, tzinfo=UTC)
    ago = lambda s: None if s is None else now - timedelta(seconds=s)  # noqa: E731
    return CameraReport("robot-1", state, ago(frame_s), ago(started_s), now, "no frame for 10 s"), now


def test_camera_health_rule() -> None:
    from app.core.camera_health import camera_problem

    report, now = _report()
    assert camera_problem(report, now, 60.0) is None
    report, now = _report("stalled")
    assert "stalled" in camera_problem(report, now, 60.0) and "no frame for 10 s" in camera_problem(report, now, 60.0)
    report, now = _report("failed")
    assert "cannot be opened" in camera_problem(report, now, 60.0)
    report, now = _report(frame_s=61.0)
    assert "61 s old" in camera_problem(report, now, 60.0)
    report, now = _report(frame_s=None, started_s=59.0)  # still within its first minute: not yet a fault
    assert camera_problem(report, now, 60.0) is None
    report, now = _report("starting", frame_s=None, started_s=61.0)
    assert "no good frame in the 61 s" in camera_problem(report, now, 60.0)
    report, now = _report("stopped", frame_s=5.0)  # stopped on purpose, frames fresh: not a camera fault
    assert camera_problem(report, now, 60.0) is None


def test_the_margin_is_to_the_spindle_s_learned_tube() -> None:
    """Where the spindle's readings have measured its tube, the MES margin is to that tube (the core the run-out is
    forecast at) for every reading, not to the bobbin type's core on readings that did not measure it."""
    from dataclasses import dataclass, field
    from datetime import UTC, datetime

    from app.core import forecast as fc
    from app.core.views import margin_view

    @dataclass
    class State:
        measurement_id: int = 1
        measured_at: datetime = datetime(2026, 1, 1, tzinfo=UTC)
        radius_mm: float = 60.0
        core_radius_mm: float | None = None
        uncertainty_mm: float = 0.05
        flags: list[str] = field(default_factory=list)
        method: str = "geometric"
        source: str = "patrol"
        shape: str | None = None
        half_angle_deg: float | None = None

    layout = load_layout(ROOT / "app" / "examples" / "layout.yaml")
    sid = "L06-12-4"
    spec = layout.spindles[sid].spec
    now = datetime(2026, 1, 1, 0, 1, tzinfo=UTC)
    plain = margin_view(layout, sid, State(), now, 3600, fc.Filter())
    assert plain.margin_mm == pytest.approx(60.0 - spec.core_radius_mm)
    learned = fc.Filter(core_sum_mm=10 * (spec.core_radius_mm + 2.0), cores=10)
    tube = fc.tube_mm(learned, spec)
    assert tube > spec.core_radius_mm + 1.5
    view = margin_view(layout, sid, State(), now, 3600, learned)
    assert view.margin_mm == pytest.approx(60.0 - tube, abs=1e-3)
    assert view.core_radius_mm == pytest.approx(tube, abs=1e-3)
