"""Helpers shared by the CLI jobs: summary files and printed tables."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._io import atomic_write_json

__all__ = ["format_table", "write_summary"]


def write_summary(
    out: Path, filename: str, command: str, parameters: dict[str, Any], body: dict[str, Any]
) -> Path:
    """Write ``out/filename`` = ``{"command", "version", "parameters", **body}`` atomically."""
    from .. import __version__

    return atomic_write_json(
        out / filename,
        {"command": command, "version": __version__, "parameters": parameters, **body},
    )


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if value == 0:
            return "0"
        if abs(value) >= 1e4 or abs(value) < 1e-3:
            return f"{value:.3g}"
        return f"{value:.3f}"
    return str(value)


def format_table(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    """A Markdown table of ``rows`` restricted to ``columns``."""
    cells = [[_cell(row.get(c)) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) if cells else len(c)
              for i, c in enumerate(columns)]
    head = "| " + " | ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)) + " |"
    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    body = ["| " + " | ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) + " |"
            for r in cells]
    return "\n".join([head, rule, *body])
