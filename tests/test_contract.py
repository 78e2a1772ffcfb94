"""Issue 15: a reading's fields are declared once (app/contract.py) and every side follows them: the database
columns, the public history, what the measurement core reports, and the worker's payload."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import inspect

from app.contract import READING_FIELDS, MeasurementCreate, MeasurementPublic, Reading, reading_fields
from app.core.vocabulary import Flag, Shape
from app.db.models import READING_COLUMNS, Measurement, SpindleState


def test_the_database_columns_follow_the_contract() -> None:
    for model in (Measurement, SpindleState):
        columns = {c.key for c in inspect(model).columns}
        assert set(READING_COLUMNS) <= columns, set(READING_COLUMNS) - columns
    assert set(READING_COLUMNS) == {"measured_at", "source", *READING_FIELDS}


def test_the_public_history_carries_every_field() -> None:
    assert set(READING_FIELDS) <= set(MeasurementPublic.model_fields)


def test_what_the_core_reports_is_a_whole_reading(demo_render, true_calibration) -> None:
    from app.core.vision.localise import Roi
    from app.core.vision.measure import measure_stereo

    _, render = demo_render
    result = measure_stereo(render.left, render.right, true_calibration, rois=[Roi(760, 560, 480, 480)])
    reported = result.bobbins[0].to_dict()
    assert set(READING_FIELDS) - {"method"} <= set(reported), "the result names every field of a reading"
    item = MeasurementCreate(client_id="c", spindle_id="s", measured_at=datetime.now(UTC), method=result.method,
                             **reading_fields(reported))
    assert item.radius_mm == round(reported["radius_mm"], 4) and item.shape == Shape.CYLINDER


def test_the_worker_payload_round_trips_under_one_rounding_rule() -> None:
    fused = Reading(radius_mm=60.123456789, uncertainty_mm=0.0512345, core_radius_mm=19.0000001,
                    core_source="measured", margin_mm=60.123456789 - 19.0000001, distance_mm=601.23456,
                    flags=[Flag.LOW_MATCH_SCORE], shape=Shape.CONE, half_angle_deg=1.234567,
                    radius_profile_mm={"top": 61.00001, "middle": 60.12345, "bottom": 59.2, "large_end": 61.5},
                    yarn_volume_cm3=12.3456)
    item = MeasurementCreate(client_id="w:1", spindle_id="M1-1", measured_at=datetime(2026, 12, 18, tzinfo=UTC),
                             **reading_fields(fused.model_dump()))
    wire = item.model_dump(mode="json")
    assert wire["radius_mm"] == 60.1235 and wire["margin_mm"] == 41.1235 and wire["distance_mm"] == 601.23
    assert wire["radius_profile_mm"]["top"] == 61.0 and wire["yarn_volume_cm3"] == 12.35
    assert wire["flags"] == ["low_match_score"] and wire["shape"] == "cone" and wire["measured_at"].endswith("Z")
    assert MeasurementCreate.model_validate(wire) == item, "what the worker sends is what the API reads"
    assert set(Reading.model_fields) == set(READING_FIELDS)


def test_no_other_class_writes_out_a_reading() -> None:
    """A class that declares most of a reading's fields is a second contract. These may: the contract itself,
    the database's columns (checked above against it), the measurement core's result (the core cannot take
    the API's contract; the test above holds it to it), and the MES margin with the core view it is made
    from (docs/mes-api.md: a contract of its own, with the status and the forecast, flat as the MES reads it).
    A new one must be added here, with its reason."""
    import ast

    from tests.conftest import ROOT

    allowed = {("app/contract.py", "Reading"), ("app/db/models.py", "_Reading"),
               ("app/core/vision/reading.py", "BobbinMeasurement"), ("app/schemas.py", "MarginPublic"),
               ("app/core/views.py", "StateView")}
    found = set()
    for path in sorted([*(ROOT / "app").rglob("*.py"), *(ROOT / "worker").rglob("*.py")]):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                names = {s.target.id for s in node.body if isinstance(s, ast.AnnAssign)
                         and isinstance(s.target, ast.Name)}
                if 2 * len(names & set(READING_FIELDS)) > len(READING_FIELDS):
                    found.add((str(path.relative_to(ROOT)), node.name))
    assert found == allowed


def test_the_public_and_create_models_derive_from_the_reading() -> None:
    assert issubclass(MeasurementPublic, MeasurementCreate) and issubclass(MeasurementCreate, Reading)
