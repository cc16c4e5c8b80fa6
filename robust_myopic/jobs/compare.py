"""Job ``robust-myopic compare``: robust-myopic learning on the fly against do-mpc's robust
multi-stage NMPC given the true model, on Example 1 and the unicycle scene
(:mod:`robust_myopic.studies.compare`; the NMPC needs the ``[compare]`` extra).

Writes ``compare.json`` (fields in ``docs/outputs.md``), ``compare.md`` (the tables
and the model advantage in words), ``compare_paths.png`` (the true paths of both controllers
per scene) and the run records in ``runs/``; prints the summary table.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ..plotting import plot_panels
from ..studies.bench import machine_info
from ..studies.compare import (
    CONTROLLERS,
    ERROR_MODELS,
    MODEL_ADVANTAGE,
    QUICK,
    SCENES,
    CompareRun,
    check_compare,
    compare_plan,
    compare_row,
    compare_runs,
    compare_summary,
)
from ..studies.nmpc import nmpc_versions
from .common import format_table, guarantee_warnings, write_page, write_summary

__all__ = ["RUN_COLUMNS", "SUMMARY_COLUMNS", "compare_job"]

#: Columns of ``compare.md``'s per-run table.
RUN_COLUMNS = (
    "scene", "controller", "error_model", "error", "seed", "collided", "min_clearance",
    "final_distance", "arrival_cycles", "decision_ms_median", "decision_ms_p95",
    "solver_failures",
)

#: Columns of the printed summary (per scene and controller; also in ``compare.md``).
SUMMARY_COLUMNS = (
    "scene", "controller", "runs", "collisions", "min_clearance", "final_distance_median",
    "final_distance_max", "arrived", "arrival_cycles_median", "arrival_cycles_max",
    "decision_ms_median", "decision_ms_p95", "solver_failures",
)


def _figure(runs: Sequence[CompareRun], out: Path) -> Path:
    """``compare_paths.png``: per scene, one panel per controller with every run's path."""
    rows = []
    for scene in dict.fromkeys(r.scene for r in runs):
        panels = []
        for controller in dict.fromkeys(r.controller for r in runs if r.scene == scene):
            records = [r.record for r in runs if (r.scene, r.controller) == (scene, controller)]
            hits = sum(r.collided for r in records)
            panels.append((f"{scene}: {controller} ({len(records)} runs, {hits} collided)",
                           records))
        rows.append(panels)
    return plot_panels(rows, out / "compare_paths.png")


def _markdown(rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> str:
    return (f"do-mpc's model advantage: {MODEL_ADVANTAGE}\n\n"
            + format_table(summary, SUMMARY_COLUMNS) + "\n\n"
            + format_table(rows, RUN_COLUMNS) + "\n")


def _settings(quick: bool, scenes: Sequence[str], errors: Mapping[str, Sequence[float]] | None,
              seeds: int | None, cycles: int | None) -> tuple[dict[str, Any], int, Any]:
    """The errors, seed count and cycles of a full or ``--quick`` study (the given ones kept;
    ``--quick``'s only for the scenes run)."""
    if not quick:
        return dict(errors or {}), 3 if seeds is None else seeds, cycles
    ours = [s for s in scenes if s in QUICK["errors"]]
    merged = {**{s: QUICK["errors"][s] for s in ours}, **dict(errors or {})}
    return merged, QUICK["seeds"] if seeds is None else seeds, (
        {s: QUICK["cycles"][s] for s in ours} if cycles is None else cycles)


def compare_job(
    out: Path, *, scenes: Sequence[str] = SCENES,
    errors: Mapping[str, Sequence[float]] | None = None,
    error_models: Sequence[str] = ERROR_MODELS, seed: int = 0, seeds: int | None = None,
    cycles: int | None = None, controllers: Sequence[str] = CONTROLLERS,
    formulation: str = "box-socp", quick: bool = False, command_line: str | None = None,
    echo: bool = True,
) -> dict[str, Any]:
    """Run the side-by-side study and write its files into ``out``.

    Parameters
    ----------
    out : Path
    scenes : sequence of str
        Among ``example1``, ``unicycle``.
    errors : mapping, optional
        Error bounds e per scene (default :data:`~robust_myopic.studies.compare.
        DEFAULT_ERRORS`, with ``quick`` one per scene); 0 runs perfect observations.
    error_models : sequence of str
        Error models (default constant and uniform); seeded ones run ``seeds`` seeds.
    seed, seeds : int
        First seed and the number of seeds (default 3, with ``quick`` 1).
    cycles : int, optional
        Cycles of every run (default: each scene's, 40 and 50; with ``quick`` 16 and 8).
    controllers : sequence of str
        ``robust-myopic`` and / or ``do-mpc`` (the NMPC needs the ``[compare]`` extra).
    formulation : str
        robust-myopic's formulation (default ``box-socp``).
    quick : bool
        The CI size (:data:`~robust_myopic.studies.compare.QUICK`).
    command_line : str, optional
        The command as typed (recorded in ``compare.json``).
    echo : bool
        Print the summary table and a progress bar.

    Raises
    ------
    InvalidParameterError
        A bad argument (before any run; see :func:`~robust_myopic.studies.compare.
        check_compare`).
    MissingExtraError
        ``do-mpc`` among the controllers without the ``[compare]`` extra.
    """
    given, n_seeds, n_cycles = _settings(quick, scenes, errors, seeds, cycles)
    kwargs: dict[str, Any] = {"scenes": tuple(scenes), "errors": given,
                              "error_models": tuple(error_models), "seed": seed,
                              "seeds": n_seeds, "cycles": n_cycles,
                              "controllers": tuple(controllers), "formulation": formulation}
    args = check_compare(**kwargs)
    versions = nmpc_versions() if "do-mpc" in args["controllers"] else None
    out = Path(out)
    total = len(compare_plan(args)) * len(args["controllers"])
    with tqdm(total=total, desc="compare", disable=not echo, leave=False) as bar, \
            guarantee_warnings(echo) as notes:
        runs = compare_runs(**kwargs, on_run=lambda _run: bar.update())
    for i, run in enumerate(runs):
        run.record.save(out / "runs", f"{i:02d}_{run.scene}_{run.controller}_{run.error_model}"
                        f"_e{run.error:g}_s{run.seed if run.seed is not None else 'x'}")
    rows = [compare_row(r) for r in runs]
    summary = compare_summary(runs)
    figure = _figure(runs, out)
    parameters = {**{k: v for k, v in args.items() if k != "seeds"}, "seed": seed,
                  "seeds": n_seeds, "quick": quick}
    body = {"command_line": command_line, "machine": {**machine_info(), **(versions or {})},
            "versions": versions, "model_advantage": MODEL_ADVANTAGE, "runs": rows,
            "summary": summary, "figures": [figure.name], "warnings": notes}
    write_summary(out, "compare.json", "compare", parameters, body)
    write_page(out, "compare.md", _markdown(rows, summary))
    if echo:
        print(format_table(summary, SUMMARY_COLUMNS))
        print(f"do-mpc's model advantage: {MODEL_ADVANTAGE}")
        print(f"wrote {out / 'compare.json'}, compare.md and {figure.name}")
    return {"command": "compare", "parameters": parameters, **body}
