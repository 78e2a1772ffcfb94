"""Issue 15: a reading's fields are declared once (app/contract.py) and every side follows them: the database
columns, the public history, what the measurement core reports, and the worker's payload."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import inspect

from app.contract import READING_FIELDS, MeasurementCreate, Reading, reading_fields
from app.core.vocabulary import Flag, Shape
from app.db.models import READING_COLUMNS, Measurement, SpindleState
from app.schemas import MeasurementPublic
from worker.fuse import Fused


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
    fused = Fused(60.123456789, 0.0512345, 19.0000001, "measured", 601.23456, 3, 3, 0.01,
                  [Flag.LOW_MATCH_SCORE], Shape.CONE, 1.234567, {"top": 61.00001, "middle": 60.12345,
                                                                 "bottom": 59.2, "large_end": 61.5}, 12.3456)
    item = MeasurementCreate(client_id="w:1", spindle_id="M1-1", measured_at=datetime(2026, 12, 18, tzinfo=UTC),
                             **reading_fields(fused))
    wire = item.model_dump(mode="json")
    assert wire["radius_mm"] == 60.1235 and wire["margin_mm"] == 41.1235 and wire["distance_mm"] == 601.23
    assert wire["radius_profile_mm"]["top"] == 61.0 and wire["yarn_volume_cm3"] == 12.35
    assert wire["flags"] == ["low_match_score"] and wire["shape"] == "cone" and wire["measured_at"].endswith("Z")
    assert MeasurementCreate.model_validate(wire) == item, "what the worker sends is what the API reads"
    assert set(Reading.model_fields) == set(READING_FIELDS)
