"""Helpers shared by the CLI jobs: summary files and printed tables."""

from __future__ import annotations

import sys
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .._io import atomic_write_json
from ..errors import GuaranteeWarning

__all__ = ["format_table", "guarantee_warnings", "write_summary"]


@contextmanager
def guarantee_warnings(echo: bool = True) -> Iterator[list[str]]:
    """Collect the :class:`~robust_myopic.errors.GuaranteeWarning` messages of the runs inside.

    Yields the list the messages are appended to (each distinct message once,
    in order); with ``echo`` each is printed to standard error as
    ``warning: ...``. Other warnings pass through unchanged.
    """
    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GuaranteeWarning)
        try:
            yield notes
        finally:
            others = []
            for item in caught:
                if issubclass(item.category, GuaranteeWarning):
                    text = str(item.message)
                    if text not in notes:
                        notes.append(text)
                else:
                    others.append(item)
    for item in others:
        warnings.warn_explicit(item.message, item.category, item.filename, item.lineno)
    if echo:
        for text in notes:
            print(f"warning: {text}", file=sys.stderr)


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
