"""Validated YAML files whose every error names its line: the shop layout and the patrol plan.

``parse_yaml_model(text, Model, name, Error)`` gives errors like
``layout.yaml line 14: machines[2].spindles[0].position: Input should be less than or equal to 4``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)


def _line_map(node: yaml.Node, path: tuple[Any, ...], out: dict[tuple[Any, ...], int]) -> None:
    out[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            k = key.value
            out[(*path, k)] = key.start_mark.line + 1
            _line_map(value, (*path, k), out)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _line_map(item, (*path, i), out)


def _where(loc: tuple[Any, ...]) -> str:
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "(top level)"


def read_text(path: Path, error: type[Exception], what: str) -> str:
    """The file's text; an unreadable file raises ``error`` naming ``what`` and the path."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None


def parse_yaml_model(text: str, model: type[M], name: str, error: type[Exception], what: str) -> M:
    """Parse ``text`` as YAML and validate it as ``model``; problems raise ``error`` naming file and line.

    ``what`` completes "the file must be a YAML mapping ..." for a file that is not a mapping.
    """
    try:
        root = yaml.compose(text)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark is not None else ""
        raise error(f"{name}{line}: not valid YAML: {getattr(exc, 'problem', exc)}") from None
    if root is None or not isinstance(data, dict):
        raise error(f"{name}: must be a YAML mapping {what}")
    lines: dict[tuple[Any, ...], int] = {}
    _line_map(root, (), lines)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = []
        for err in exc.errors():
            loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
            line_no = next((lines[loc[:n]] for n in range(len(loc), -1, -1) if loc[:n] in lines), None)
            msg = err["msg"].removeprefix("Value error, ")
            problems.append(f"{name} line {line_no}: {_where(loc)}: {msg}" if line_no else f"{name}: {msg}")
        raise error("; ".join(problems)) from None
