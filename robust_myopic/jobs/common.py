"""Helpers shared by the CLI jobs: summary files, results pages and printed tables."""

from __future__ import annotations

import json
import sys
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

from .._io import atomic_write_bytes, atomic_write_json
from ..errors import CodegenError, GuaranteeWarning
from ..problem import Problem
from ..solvers.codegen import MANIFEST
from .provenance import page_header, provenance

__all__ = ["capture_problems", "codegen_configs", "finish_runs_job", "format_table",
           "guarantee_warnings", "write_page", "write_summary"]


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
    """Write ``out/filename`` = ``{"command", "version", "parameters", **body, "provenance"}``
    atomically (``provenance``: the commit, machine and command line, :mod:`.provenance`)."""
    from .. import __version__

    return atomic_write_json(
        out / filename,
        {"command": command, "version": __version__, "parameters": parameters, **body,
         "provenance": provenance()},
    )


def write_page(out: Path, filename: str, tables: str, note: str | None = None) -> Path:
    """Write ``out/filename``: ``tables`` (Markdown) headed by the command line, the commit,
    the machine and the time (:func:`.provenance.page_header`), atomically. These files are the
    documentation's results pages (:mod:`robust_myopic.studies.refresh`)."""
    text = page_header(provenance(), note) + "\n" + tables.strip() + "\n"
    return atomic_write_bytes(Path(out) / filename, text.encode())


def finish_runs_job(
    out: Path, command: str, parameters: dict[str, Any], rows: list[dict[str, Any]],
    figures: Sequence[str], notes: list[str], columns: Sequence[str], echo: bool,
) -> dict[str, Any]:
    """The end of a scenario job: ``out/summary.json`` with ``runs``, ``figures`` and
    ``warnings``, ``out/summary.md`` and the printed table of ``columns``; returns the summary
    dictionary."""
    body = {"runs": rows, "figures": list(figures), "warnings": notes}
    write_summary(out, "summary.json", command, parameters, body)
    table = format_table(rows, columns)
    write_page(out, "summary.md", table)
    if echo:
        print(table)
        print(f"wrote {out / 'summary.json'}, summary.md and {', '.join(figures) or 'no figure'}")
    return {"command": command, "parameters": parameters, **body}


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


def capture_problems(run: Any) -> list[Problem]:
    """The decision problem of every cycle of ``run(on_cycle)`` (a scenario run)."""
    problems: list[Problem] = []

    def keep(event: Any) -> None:
        assert event.controller.last_problem is not None
        problems.append(event.controller.last_problem)

    run(keep)
    return problems


def codegen_configs(config: Any, solver: str | None, dirs: Sequence[Path] | None,
                    scenario: str, formulation: str, controllers: Sequence[str]
                    ) -> dict[str, Any]:
    """Per controller, ``config`` with the ``codegen_dir`` of its export (``solver="CODEGEN"``).

    Without ``solver="CODEGEN"`` every controller gets ``config`` (``dirs`` must be empty).

    Raises
    ------
    CodegenError
        ``dirs`` without ``solver="CODEGEN"``, an unreadable export, or no export of
        ``scenario`` / ``formulation`` for a needed controller (the message gives the
        ``robust-myopic export`` command that makes it).
    """
    if str(solver or "").upper() != "CODEGEN":
        if dirs:
            raise CodegenError("codegen_dir is used only with solver CODEGEN; pass "
                               "--solver CODEGEN or drop --codegen-dir")
        return dict.fromkeys(controllers, config)
    found: dict[str, Path] = {}
    for d in dirs or []:
        try:
            manifest = json.loads((Path(d) / MANIFEST).read_text())
        except (OSError, ValueError) as exc:
            raise CodegenError(f"codegen_dir {str(d)!r} has no readable export.json "
                               f"({exc}); create it with robust-myopic export") from exc
        if manifest.get("scenario") == scenario and manifest.get("formulation") == formulation:
            found.setdefault(str(manifest.get("controller")), Path(d))
    configs = {}
    for name in controllers:
        if name not in found:
            raise CodegenError(
                f"codegen_dir has no export of the {name} {scenario} controller with "
                f"{formulation}; create one with robust-myopic export --scenario {scenario} "
                f"--formulation {formulation} --controller {name} --out DIR and pass it")
        options = {**config.formulation_options, "codegen_dir": str(found[name])}
        configs[name] = replace(config, formulation_options=options)
    return configs
