"""Issue 15: one vocabulary. Every status, shape, flag, state and method is spelled once, in app/core/vocabulary.py;
elsewhere the code names the member. A misspelled flag had silently switched off the forecast's distrust."""

from __future__ import annotations

import re
from enum import StrEnum
from pathlib import Path

import httpx

from app.core import vocabulary
from tests.conftest import ROOT, WRITER_KEY, Server

VOCABULARIES = [v for v in vars(vocabulary).values()
                if isinstance(v, type) and issubclass(v, StrEnum) and v is not StrEnum]
# Quoted words that are another thing's word, not the vocabulary's (file, word): why each is allowed.
OTHER_WORDS = {
    ("app/api/routes/health.py", "ok"),  # a health check's verdict, not a spindle status
    ("worker/sender.py", "ok"),  # the worker's view of the API
    ("worker/sender.py", "unknown"),
    ("app/settings.py", "patrol"),  # the setting YARN_PATROL
    ("app/simulation/patrol.py", "empty"),  # a simulated loom's stop while its bobbin is empty
    ("worker/frames.py", "empty"),  # why a frame was skipped (an empty buffer)
}


def _sources() -> list[Path]:
    files = [*sorted((ROOT / "app").rglob("*.py")), *sorted((ROOT / "worker").rglob("*.py"))]
    return [p for p in files if p.name != "vocabulary.py" and "migrations" not in p.parts]


def test_no_vocabulary_word_is_spelled_outside_the_vocabulary() -> None:
    words = {member.value for v in VOCABULARIES for member in v}
    found = []
    for path in _sources():
        rel = str(path.relative_to(ROOT))
        for number, line in enumerate(path.read_text().split("\n"), 1):
            for word in re.findall(r"""["']([a-z_]+)["']""", line):
                if word in words and (rel, word) not in OTHER_WORDS:
                    found.append(f"{rel}:{number}: {word!r}")
    assert found == [], "spell these through app.core.vocabulary:\n" + "\n".join(found)


def test_the_vocabulary_is_the_wire_format() -> None:
    """Members are the strings the API and the database carry: stored data reads back unchanged."""
    assert vocabulary.Flag.LOW_MATCH_SCORE == "low_match_score" and f"{vocabulary.Shape.CONE}" == "cone"
    statuses = list(vocabulary.Status)
    assert statuses[0] == "empty" and statuses[-1] == "ok", "most urgent first (the dashboard ranks by it)"
    assert set(vocabulary.Flag) >= vocabulary.DISTRUSTED


def test_an_unknown_flag_is_refused_at_the_boundary(server: Server) -> None:
    def post(client_id: str, flags: list[str]) -> httpx.Response:
        return httpx.post(server.url + "/measurements", headers={"X-API-Key": WRITER_KEY}, json={"measurements": [
            {"client_id": client_id, "spindle_id": "M1-1", "measured_at": "2026-12-13T08:00:00Z", "radius_mm": 60.0,
             "uncertainty_mm": 0.05, "flags": flags}]})

    r = post("misspelled", ["low_match_scor"])
    assert r.status_code == 422 and r.json()["field"] == "measurements.0.flags.0"
    assert "low_match_score" in r.json()["detail"], "the answer names the words allowed"
    assert post("spelled", ["low_match_score", "frames_disagree"]).status_code == 201
