"""Job ``robust-myopic scenario NAME``: a shipped standard case (:data:`~robust_myopic.jobs.
cases.CASES`: ``unicycle``, ``vanderpol``, ``aircraft``, ``quadrotor``), robust with and
without memory (and nominal) under the chosen error models, against perfect observations."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .._validate import positive_float, positive_int
from ..errors import InvalidParameterError
from ..sim.observation import check_error_model
from ..sim.record import RunRecord
from ..solvers import check_formulation
from ..studies.scenarios.unicycle import ARRIVAL_MARGIN_M, arrival_cycles
from .cases import CASES, UNICYCLE_COLUMNS, Case
from .common import finish_runs_job, guarantee_warnings

__all__ = ["ARRIVAL_MARGIN_M", "SCENARIOS", "TABLE_COLUMNS", "scenario_job"]

#: The shipped cases.
SCENARIOS = tuple(CASES)

#: Columns of the unicycle's printed table (each case has its own: ``CASES[name].columns``).
TABLE_COLUMNS = UNICYCLE_COLUMNS


def _row(rec: RunRecord, case: Case, cfg: Any, reference: RunRecord | None,
         seed: int | None) -> dict[str, Any]:
    """The summary row of one run with the case's fields (documented in ``docs/outputs.md``)."""
    radius = float(rec.error or 0.0) + ARRIVAL_MARGIN_M
    arrived = arrival_cycles(rec, radius, cfg.cycle_duration)
    ref = (arrival_cycles(reference, radius, cfg.cycle_duration) if reference is not None
           else arrived)
    return {
        **rec.summary(), "case": case.name, "seed": seed,
        "memory": bool(rec.parameters.get("memory")),
        "model_window": int(rec.parameters.get("model_window", 1)),
        **case.metrics(rec, cfg), "arrival_radius_m": radius,
        "arrival_cycles": arrived, "reference_arrival_cycles": ref,
        "arrival_ratio": None if arrived is None or not ref else arrived / ref,
        "reached_goal": arrived is not None,
    }


def _case(name: str) -> Case:
    if name not in CASES:
        raise InvalidParameterError(f"unknown scenario {name!r}; shipped cases are "
                                    f"{list(SCENARIOS)}")
    return CASES[name]


def _runs(case: Case, cfg: Any, errs: Sequence[float], models: Sequence[str],
          seeds: range, memory_off: bool, nominal: bool,
          common: dict[str, Any]) -> list[tuple[RunRecord, int | None]]:
    """The reference, then per error, error model and seed: robust, memory off, nominal."""
    runs: list[tuple[RunRecord, int | None]] = [
        (case.run(cfg, controller="robust", delta=0.0, **common), None)]
    no_memory_cfg = replace(cfg, memory=False, model_window=1)
    for e in errs:
        for model in models:
            for k in seeds:
                kw = {**common, "error": e, "error_model": model, "seed": k}
                runs.append((case.run(cfg, controller="robust", delta=e, **kw), k))
                if memory_off and case.memory_off is not None:
                    runs.append((case.run(cfg, controller="robust", delta=e,
                                          **case.memory_off, **kw), k))
                elif memory_off:
                    runs.append((case.run(no_memory_cfg, controller="robust", delta=e, **kw),
                                 k))
                if nominal:
                    runs.append((case.run(cfg, controller="nominal", **kw), k))
    return runs


def scenario_job(
    out: Path,
    name: str = "unicycle",
    *,
    errors: Sequence[float] = (0.3, 0.6, 1.0),
    error_models: Sequence[str] | None = None,
    formulation: str = "box-socp",
    solver: str | None = None,
    seed: int = 0,
    seeds: int = 1,
    cycles: int | None = None,
    memory_off: bool | None = None,
    nominal: bool = True,
    config: Any | None = None,
    command: str = "scenario",
    echo: bool = True,
) -> dict[str, Any]:
    """Run a shipped case: the robust controller with perfect observations (the reference),
    then for every error ``e``, error model and seed (``seed … seed + seeds - 1``) the robust
    controller with ``Δ = e`` and the case's memory, the same with memory off (``memory_off``;
    default: the case's, on for the unicycle only) and the nominal one (``nominal``).

    ``error_models`` default to the case's (the unicycle: uniform; the others: constant,
    uniform, adversarial). Writes ``out/summary.json`` (one row per run: the record's summary
    plus ``case``, ``seed``, ``memory``, ``model_window``, the case's metrics (the unicycle's
    ``axle_min_clearance``, the Van der Pol's ``max_abs_x1`` / ``max_abs_x2``, the aircraft's
    ``final_speed_mps``, the quadrotor's ``ceiling_hit``, ``max_altitude_m``,
    ``final_altitude_error_m``, ``max_abs_roll_rad``, ``roll_limit_exceeded``, ``flipped``),
    ``arrival_radius_m``, ``arrival_cycles``, ``reference_arrival_cycles``, ``arrival_ratio``,
    ``reached_goal``),
    ``out/<name>_paths.png``, ``out/<name>_memory.png`` and the records in ``out/runs/``.

    Raises
    ------
    InvalidParameterError
        An unknown case, error model or formulation; a non-positive error or cycle count.
    """
    case = _case(name)
    errs = [positive_float(e, "errors") for e in errors]
    models = [check_error_model(m) for m in (case.error_models if error_models is None
                                             else error_models)]
    check_formulation(formulation)
    n_seeds, first = positive_int(seeds, "seeds"), positive_int(seed, "seed", minimum=0)
    cfg = config or case.config()
    if cycles is not None:
        cfg = replace(cfg, cycles=positive_int(cycles, "cycles"))
    memory_off = case.memory_off_default if memory_off is None else bool(memory_off)
    out = Path(out)
    common: dict[str, Any] = {"formulation": formulation, "solver": solver}
    with guarantee_warnings(echo) as notes:
        runs = _runs(case, cfg, errs, models, range(first, first + n_seeds), memory_off,
                     nominal, common)
    reference = runs[0][0]
    for i, (rec, s) in enumerate(runs):
        rec.save(out / "runs", f"{i:02d}_{rec.controller}_{rec.error_model}_e{rec.error or 0:g}"
                 f"_s{s or 0}{'' if rec.parameters.get('memory') else '_nomem'}")
    rows = [_row(r, case, cfg, None if r is reference else reference, s) for r, s in runs]
    figures = case.figures(reference, [r for r, _ in runs[1:]], cfg, out)
    parameters = {**cfg.to_dict(), "case": name, "errors": errs, "error_models": models,
                  "memory_off": memory_off, "nominal": nominal, "seed": seed, "seeds": seeds,
                  **common}
    return finish_runs_job(out, command, parameters, rows, [f.name for f in figures], notes,
                           case.columns, echo)
