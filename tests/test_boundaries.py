"""Functional core, imperative shell: the pure modules import no web, database, network or worker code."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.conftest import ROOT

CORE = sorted((ROOT / "app" / "core").rglob("*.py"))  # the pure core is a folder: every module in it
PURE = [*CORE, *sorted((ROOT / "app" / "simulation").glob("*.py")),
        *(ROOT / "app" / name for name in ("ui/chart.py", "contract.py")),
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


def test_the_core_is_the_folder_of_the_rules() -> None:
    """Issue 15: the domain rules live in app/core, not as a list of modules spread over the package."""
    names = {p.relative_to(ROOT / "app" / "core").as_posix() for p in CORE}
    assert {"yarn.py", "forecast.py", "schedule.py", "vocabulary.py", "views.py", "vision/measure.py"} <= names
    assert not [p for p in (ROOT / "app").glob("*.py") if p.stem in ("yarn", "forecast", "schedule", "vocabulary")]


@pytest.mark.parametrize("path", CORE, ids=lambda p: str(p.relative_to(ROOT / "app" / "core")))
def test_measurement_never_imports_the_renderer(path: Path) -> None:
    """Issue 10: measurement must not depend on how the frames it is tested with were made."""
    bad = [n for n in _imports(path) if n == "app.simulation" or n.startswith("app.simulation.")]
    assert bad == [], f"{path.relative_to(ROOT)} imports {bad}"


def _writes_environment(tree: ast.AST) -> list[int]:
    """Lines that change this process's environment: ``os.environ[...] = ``, ``del os.environ[...]``,
    ``os.environ.setdefault/pop/update/clear(...)``, ``os.putenv``/``os.unsetenv``."""
    def is_environ(node: ast.AST) -> bool:
        return isinstance(node, ast.Attribute) and node.attr == "environ"

    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign | ast.AugAssign | ast.Delete):
            targets = node.targets if isinstance(node, ast.Assign | ast.Delete) else [node.target]
            lines += [node.lineno for t in targets if isinstance(t, ast.Subscript) and is_environ(t.value)]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            mutates = node.func.attr in ("setdefault", "pop", "update", "clear", "popitem", "__setitem__")
            if (mutates and is_environ(node.func.value)) or node.func.attr in ("putenv", "unsetenv"):
                lines.append(node.lineno)
    return sorted(lines)


SHIPPED = sorted([*(ROOT / "app").rglob("*.py"), *(ROOT / "worker").rglob("*.py")])


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_nothing_writes_the_environment(path: Path) -> None:
    """Issue 15: settings are objects the CLI builds and passes in; a child process gets its settings in its
    own environment (``env=``), never by changing this process's."""
    assert _writes_environment(ast.parse(path.read_text())) == [], f"{path.name} changes os.environ"


def test_the_environment_check_sees_a_write() -> None:
    code = ("import os\nos.environ['A'] = '1'\nos.environ.setdefault('B', '2')\ndel os.environ['A']\n"
            "os.putenv('C', '')\n")
    assert _writes_environment(ast.parse(code)) == [2, 3, 4, 5]
