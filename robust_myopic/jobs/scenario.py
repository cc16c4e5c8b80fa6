"""Job ``robust-myopic scenario NAME``: a shipped standard case, robust with and without
memory (and nominal) under the chosen error models, against perfect observations."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .._validate import positive_float, positive_int
from ..errors import InvalidParameterError
from ..plotting import plot_memory, plot_plane
from ..sim.observation import check_error_model
from ..sim.record import RunRecord
from ..solvers import check_formulation
from ..studies.scenarios.unicycle import (
    UnicycleConfig,
    arrival_cycles,
    axle_clearance,
    run_unicycle,
)
from .common import finish_runs_job, guarantee_warnings

__all__ = ["ARRIVAL_MARGIN_M", "SCENARIOS", "TABLE_COLUMNS", "scenario_job"]

#: The shipped cases.
SCENARIOS = ("unicycle",)

#: A run has arrived when its true point comes within ``e + ARRIVAL_MARGIN_M`` of the goal.
ARRIVAL_MARGIN_M = 0.5

#: Columns of the printed table.
TABLE_COLUMNS = (
    "controller", "memory", "error_model", "error", "seed", "collided", "min_clearance",
    "axle_min_clearance", "final_distance", "arrival_cycles", "arrival_ratio",
    "fallback_cycles", "audit_inside_fraction",
)


def _row(rec: RunRecord, name: str, cfg: UnicycleConfig, reference: RunRecord | None,
         seed: int | None) -> dict[str, Any]:
    """The summary row of one run with the scene's fields (documented in the README)."""
    radius = float(rec.error or 0.0) + ARRIVAL_MARGIN_M
    arrived = arrival_cycles(rec, radius, cfg.cycle_duration)
    ref = (arrival_cycles(reference, radius, cfg.cycle_duration) if reference is not None
           else arrived)
    return {
        **rec.summary(), "case": name, "seed": seed,
        "memory": bool(rec.parameters.get("memory")),
        "model_window": int(rec.parameters.get("model_window", 1)),
        "axle_min_clearance": axle_clearance(rec, cfg), "arrival_radius_m": radius,
        "arrival_cycles": arrived, "reference_arrival_cycles": ref,
        "arrival_ratio": None if arrived is None or not ref else arrived / ref,
    }


def scenario_job(
    out: Path,
    name: str = "unicycle",
    *,
    errors: Sequence[float] = (0.3, 0.6, 1.0),
    error_models: Sequence[str] = ("uniform",),
    formulation: str = "box-socp",
    solver: str | None = None,
    seed: int = 0,
    seeds: int = 1,
    cycles: int | None = None,
    memory_off: bool = True,
    nominal: bool = True,
    config: UnicycleConfig | None = None,
    command: str = "scenario",
    echo: bool = True,
) -> dict[str, Any]:
    """Run a shipped case: the robust controller with perfect observations (the reference),
    then for every error ``e``, error model and seed (``seed … seed + seeds - 1``) the robust
    controller with ``Δ = e`` and the case's memory, the same with memory off (``memory_off``)
    and the nominal one (``nominal``).

    Writes ``out/summary.json`` (one row per run: the record's summary plus ``case``, ``seed``,
    ``memory``, ``model_window``, ``axle_min_clearance``, ``arrival_radius_m``,
    ``arrival_cycles``, ``reference_arrival_cycles``, ``arrival_ratio``),
    ``out/<name>_paths.png``, ``out/<name>_memory.png`` and the records in ``out/runs/``.

    Raises
    ------
    InvalidParameterError
        An unknown case, error model or formulation; a non-positive error or cycle count.
    """
    if name not in SCENARIOS:
        raise InvalidParameterError(f"unknown scenario {name!r}; shipped cases are "
                                    f"{list(SCENARIOS)}")
    errs = [positive_float(e, "errors") for e in errors]
    models = [check_error_model(m) for m in error_models]
    check_formulation(formulation)
    n_seeds, first = positive_int(seeds, "seeds"), positive_int(seed, "seed", minimum=0)
    cfg = config or UnicycleConfig()
    if cycles is not None:
        cfg = replace(cfg, cycles=positive_int(cycles, "cycles"))
    out = Path(out)
    common: dict[str, Any] = {"formulation": formulation, "solver": solver}
    reference = run_unicycle(cfg, controller="robust", delta=0.0, **common)
    runs: list[tuple[RunRecord, int | None]] = [(reference, None)]
    with guarantee_warnings(echo) as notes:
        for e in errs:
            for model in models:
                for k in range(first, first + n_seeds):
                    kw = {**common, "error": e, "error_model": model, "seed": k}
                    runs.append((run_unicycle(cfg, controller="robust", delta=e, **kw), k))
                    if memory_off:
                        runs.append((run_unicycle(cfg, controller="robust", delta=e,
                                                  memory=False, model_window=1, **kw), k))
                    if nominal:
                        runs.append((run_unicycle(cfg, controller="nominal", **kw), k))
    for i, (rec, s) in enumerate(runs):
        rec.save(out / "runs", f"{i:02d}_{rec.controller}_{rec.error_model}_e{rec.error or 0:g}"
                 f"_s{s or 0}{'' if rec.parameters.get('memory') else '_nomem'}")
    rows = [_row(r, name, cfg, None if r is reference else reference, s) for r, s in runs]
    records = [r for r, _ in runs]
    with_memory = [r for r in records[1:] if r.parameters.get("memory")]
    figures = [plot_plane([reference, *with_memory], out / f"{name}_paths.png",
                          f"{name}: perfect observations and the robust runs with memory")]
    if any(c.consistent_set for r in with_memory for c in r.cycles):
        figures.append(plot_memory(with_memory, 1, out / f"{name}_memory.png",
                                   f"{name}: the consistent set of p2 with memory"))
    parameters = {**cfg.to_dict(), "case": name, "errors": errs, "error_models": models,
                  "memory_off": memory_off, "nominal": nominal, "seed": seed, "seeds": seeds,
                  **common}
    return finish_runs_job(out, command, parameters, rows, [f.name for f in figures], notes,
                           TABLE_COLUMNS, echo)
