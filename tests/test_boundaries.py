"""Functional core, imperative shell: the pure modules import no web, database, network or worker code."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.conftest import ROOT

PURE = [*sorted((ROOT / "app" / "vision").glob("*.py")), *sorted((ROOT / "app" / "simulation").glob("*.py")),
        *(ROOT / "app" / name for name in ("yarn.py", "forecast.py", "schedule.py", "ui/chart.py",
                                           "vocabulary.py", "contract.py")),
        *(ROOT / "worker" / name for name in ("watchdog.py", "frames.py", "fuse.py"))]
BANNED = ("fastapi", "starlette", "sqlalchemy", "alembic", "httpx", "uvicorn", "prometheus_client", "worker",
          "app.api", "app.db", "app.store", "app.main", "app.settings")


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
    return names


@pytest.mark.parametrize("path", PURE, ids=lambda p: str(p.relative_to(ROOT)))
def test_pure_module_imports(path: Path) -> None:
    bad = [n for n in _imports(path) if any(n == b or n.startswith(b + ".") for b in BANNED)]
    assert bad == [], f"{path.relative_to(ROOT)} imports {bad}"


@pytest.mark.parametrize("path", sorted((ROOT / "app" / "vision").glob("*.py")), ids=lambda p: p.name)
def test_measurement_never_imports_the_renderer(path: Path) -> None:
    """Issue 10: measurement must not depend on how the frames it is tested with were made."""
    bad = [n for n in _imports(path) if n == "app.simulation" or n.startswith("app.simulation.")]
    assert bad == [], f"{path.relative_to(ROOT)} imports {bad}"
