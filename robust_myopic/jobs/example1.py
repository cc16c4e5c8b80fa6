"""Job ``robust-myopic example1``: the paper's Example 1 (Figs. s1 and s2)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .._validate import positive_float, positive_int
from ..plotting import plot_comparison, plot_memory, plot_plane
from ..sim.observation import check_error_model
from ..sim.record import RunRecord
from ..solvers import check_formulation
from ..studies.scenarios.example1 import Example1Config, run_example1
from .common import codegen_configs, finish_runs_job, guarantee_warnings

__all__ = ["TABLE_COLUMNS", "example1_job"]

#: Columns of the printed table.
TABLE_COLUMNS = (
    "controller", "formulation", "error", "delta", "collided", "min_clearance",
    "final_distance", "cycles", "fallback_cycles", "solve_time_median_s",
)


def example1_job(
    out: Path,
    *,
    errors: Sequence[float] = (),
    delta_ratio: float = 1.5,
    error_model: str = "constant",
    formulation: str = "sampling",
    solver: str | None = None,
    seed: int = 0,
    config: Example1Config | None = None,
    command: str = "example1",
    echo: bool = True,
    codegen_dirs: Sequence[Path] | None = None,
    memory: bool | None = None,
    model_window: int = 1,
) -> dict[str, Any]:
    """Run Example 1 with perfect observations and, for each error ``e``, nominal vs robust.

    Writes ``out/summary.json``, ``out/example1_s1.png`` (perfect observations),
    ``out/example1_s2.png`` (when errors are given) and per-run records in
    ``out/runs/``. Returns the summary dictionary. A ``delta_ratio`` below 1
    runs, but the robust runs lose the paper's guarantee: each is said on
    standard error and listed in the summary's ``warnings``. With
    ``solver="CODEGEN"``, ``codegen_dirs`` are export directories; each run uses the
    one exported for its controller (nominal or robust). ``memory=True`` carries the robust
    controller's consistent set across cycles and adds ``out/example1_memory.png`` (None: the
    configuration's, off);
    ``model_window`` the cycles its model is identified from.
    """
    errs = [positive_float(e, "errors") for e in errors]
    ratio = positive_float(delta_ratio, "delta_ratio")
    check_error_model(error_model)
    check_formulation(formulation)
    cfg = config or Example1Config()
    if memory is not None:
        cfg = replace(cfg, memory=bool(memory))
    if model_window != 1:
        cfg = replace(cfg, model_window=positive_int(model_window, "model_window"))
    configs = codegen_configs(cfg, solver, codegen_dirs, "example1", formulation,
                              ["nominal", "robust"] if errs else ["nominal"])
    out = Path(out)
    runs: list[RunRecord] = [
        run_example1(configs["nominal"], controller="nominal", formulation=formulation,
                     solver=solver)
    ]
    nominal: list[RunRecord] = []
    robust: list[RunRecord] = []
    with guarantee_warnings(echo) as notes:
        for e in errs:
            nominal.append(run_example1(configs["nominal"], controller="nominal", error=e,
                                        error_model=error_model, formulation=formulation,
                                        solver=solver, seed=seed))
            robust.append(run_example1(configs["robust"], controller="robust", error=e,
                                       delta=ratio * e,
                                       error_model=error_model, formulation=formulation,
                                       solver=solver, seed=seed))
    runs += [r for pair in zip(nominal, robust, strict=True) for r in pair]
    for i, rec in enumerate(runs):
        rec.save(out / "runs", f"{i:02d}_{rec.controller}_e{rec.error or 0:g}")
    figures = [plot_plane(runs[:1], out / "example1_s1.png",
                          "Example 1, perfect observations")]
    if errs:
        figures.append(plot_comparison(nominal, robust, out / "example1_s2.png"))
    if any(c.consistent_set for r in robust for c in r.cycles):
        figures.append(plot_memory(robust, cfg.error_component, out / "example1_memory.png",
                                   "Example 1: the consistent set with memory"))
    rows = [r.summary() for r in runs]
    parameters = {
        **cfg.to_dict(), "errors": errs, "delta_ratio": ratio, "error_model": error_model,
        "formulation": formulation, "solver": solver, "seed": seed,
        "codegen_dirs": [str(d) for d in codegen_dirs or []],
    }
    return finish_runs_job(out, command, parameters, rows, [f.name for f in figures], notes,
                           TABLE_COLUMNS, echo)
