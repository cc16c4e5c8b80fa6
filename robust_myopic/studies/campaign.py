"""Monte Carlo safety campaigns: seeded draws, any executor, loss-free and resumable.

Each campaign run ``i`` draws a scenario from ``numpy.random.SeedSequence((seed,
scenario_id, i))`` — start, obstacle placement, error model (the four models in
turn), error bound ``e`` and the robust bound ``Δ = ratio·e`` with ``ratio >= 1``
— and simulates, for every selected formulation, the nominal and the robust
controller on it. Runs are submitted to any :class:`concurrent.futures.Executor`
(serial, a process pool, or Dask's ``Client.get_executor()``); because every
run carries its own seed, the results do not depend on the executor. Each
finished run is written atomically to ``DIR/runs/<scenario>-<index>.json``; a
restarted campaign skips the runs already on disk.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_json
from ..errors import InvalidParameterError, RobustMyopicError
from ..sim.observation import ERROR_MODELS
from .executors import SerialExecutor

__all__ = [
    "SCENARIOS",
    "RunSpec",
    "aggregate",
    "draw",
    "execute",
    "finished_runs",
    "quantiles",
    "run_campaign",
    "throughput",
]

SCENARIOS = ("example1", "asteroid")
_ERROR_MODELS = ("constant", "uniform", "random-walk", "adversarial")
assert set(_ERROR_MODELS) == set(ERROR_MODELS)


@dataclass(frozen=True)
class RunSpec:
    """One campaign draw."""

    scenario: str
    index: int
    seed: int
    error_model: str
    error: float
    ratio: float
    start_offset: tuple[float, ...]
    obstacle_offset: tuple[float, ...]
    obstacle_radius: float

    @property
    def delta(self) -> float:
        """The robust bound ``Δ = ratio · e`` (>= e)."""
        return self.ratio * self.error

    @property
    def run_id(self) -> str:
        """File stem of the run."""
        return f"{self.scenario}-{self.index:06d}"


def draw(scenario: str, index: int, campaign_seed: int) -> RunSpec:
    """The seeded scenario of campaign run ``index`` (independent of every other run)."""
    if scenario not in SCENARIOS:
        raise InvalidParameterError(
            f"unknown scenario {scenario!r}; valid scenarios are {list(SCENARIOS)}"
        )
    sid = SCENARIOS.index(scenario)
    rng = np.random.default_rng(np.random.SeedSequence((int(campaign_seed), sid, int(index))))
    model = _ERROR_MODELS[index % len(_ERROR_MODELS)]
    start: tuple[float, ...]
    obstacle: tuple[float, ...]
    if scenario == "example1":
        error = float(rng.uniform(0.5, 2.5))
        ratio = float(rng.uniform(1.0, 1.5))
        start = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)))
        obstacle = (float(rng.uniform(-5, 5)),)
        radius = float(rng.uniform(13.0, 17.0))
    else:
        error = float(rng.uniform(1.0, 4.0))
        ratio = float(rng.uniform(1.0, 2.0))
        start = tuple(float(v) for v in rng.uniform(-10, 10, 3))
        obstacle = tuple(float(v) for v in rng.uniform(-3, 3, 2))
        radius = float(rng.uniform(13.0, 17.0))
    return RunSpec(scenario, int(index), int(rng.integers(2**31 - 1)), model, error, ratio,
                   start, obstacle, radius)


def execute(
    scenario: str, index: int, campaign_seed: int, formulations: Sequence[str],
    cycles: int | None = None, sampling_options: dict[str, Any] | None = None,
    side_information: bool = True, memory: bool | None = None,
    controllers: Sequence[str] = ("nominal", "robust"), model_window: int = 1,
) -> dict[str, Any]:
    """Simulate one draw for every formulation and controller (top-level: picklable).

    ``sampling_options`` configure the exact sampling solver (e.g. a coarser grid
    for large campaigns: its hard-constraint test is exact at any grid size).
    ``side_information=False`` runs the robust lander without its side information
    (the certificate then covers observation error on an exactly control-affine model);
    ``memory`` (None: the scenario's default) carries the robust controller's consistent set
    across cycles (:mod:`robust_myopic.memory`); ``model_window`` the cycles its model is
    identified from (:mod:`robust_myopic.model_memory`); ``controllers`` (default both) which
    controllers run.
    """
    spec = draw(scenario, index, campaign_seed)
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    for formulation in formulations:
        for controller in controllers:
            delta = spec.delta if controller == "robust" else None
            options = sampling_options if formulation == "sampling" else None
            try:
                record = _simulate(spec, controller, delta, formulation, cycles, options,
                                   side_information, memory, model_window)
                row = record.summary()
            except RobustMyopicError as exc:
                row = {"scenario": scenario, "controller": controller, "formulation": formulation,
                       "error_model": spec.error_model, "error": spec.error, "delta": delta,
                       "status": f"error: {exc}", "collided": None}
            rows.append(row)
    return {"spec": {**asdict(spec), "delta": spec.delta}, "results": rows,
            "wall_time_s": time.perf_counter() - start}


def _simulate(spec: RunSpec, controller: str, delta: float | None, formulation: str,
              cycles: int | None, options: dict[str, Any] | None,
              side_information: bool = True, memory: bool | None = None,
              model_window: int = 1) -> Any:
    """One run of the draw: its scenario, perturbed as drawn, with one controller."""
    from .scenarios import AsteroidConfig, perturbed_config, run_scenario

    cfg = perturbed_config(spec.scenario, spec.start_offset, spec.obstacle_offset,
                           spec.obstacle_radius, cycles=cycles, formulation_options=options)
    if not side_information and isinstance(cfg, AsteroidConfig):
        cfg = replace(cfg, side_information=False)
    if memory is not None:
        cfg = replace(cfg, memory=bool(memory))
    if model_window != 1:
        cfg = replace(cfg, model_window=int(model_window))
    return run_scenario(spec.scenario, cfg, controller=controller, error=spec.error,
                        delta=delta, error_model=spec.error_model, formulation=formulation,
                        seed=spec.seed)


def _finished(folder: Path, scenario: str) -> set[int]:
    """Indices of the runs already on disk; stale temporary files are removed."""
    folder.mkdir(parents=True, exist_ok=True)
    for tmp in folder.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
    done = set()
    for path in folder.glob(f"{scenario}-*.json"):
        try:
            done.add(int(path.stem.split("-")[-1]))
        except ValueError:
            continue
    return done


def finished_runs(out: Path, scenario: str, runs: int) -> int:
    """How many of the first ``runs`` runs of a campaign folder are already on disk."""
    return len(_finished(Path(out) / "runs", scenario) & set(range(runs)))


def throughput(results: Sequence[dict[str, Any]], executed: int, wall_s: float,
               workers: int) -> dict[str, Any]:
    """Campaign throughput: one *run* is one draw with every formulation, nominal and robust.

    ``runs_per_minute`` counts the runs this invocation executed (resumed ones
    excluded) over its wall time; ``runs_per_minute_per_core`` divides by the
    workers; ``run_wall_median_s`` is the median wall time of one run on one
    worker (over every result, resumed ones included).
    """
    walls = [float(r["wall_time_s"]) for r in results if "wall_time_s" in r]
    rate = executed / (wall_s / 60.0) if executed and wall_s > 0 else None
    return {
        "invocation_wall_s": float(wall_s), "runs_executed": int(executed),
        "workers": int(workers), "runs_per_minute": rate,
        "runs_per_minute_per_core": None if rate is None else rate / max(1, workers),
        "run_wall_median_s": float(np.median(walls)) if walls else None,
    }


def run_campaign(
    scenario: str, runs: int, *, seed: int = 0, formulations: Sequence[str] = ("box-socp",),
    executor: Executor, out: Path, cycles: int | None = None, progress: Any = None,
    sampling_options: dict[str, Any] | None = None, side_information: bool = True,
    memory: bool | None = None, controllers: Sequence[str] = ("nominal", "robust"),
    model_window: int = 1, written_by: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Run (or resume) a campaign; returns the ``runs`` results in index order (a resumed
    draw keeps the rows it was written with). ``written_by`` (e.g. the commit) is stored in
    each run file this invocation writes, so that a resumed campaign can say what wrote it."""
    folder = Path(out) / "runs"
    done = _finished(folder, scenario)
    todo = [i for i in range(runs) if i not in done]
    if progress is not None:
        progress(len(done & set(range(runs))))
    # a bounded window of tasks in flight: each finished run is written before more are queued
    # (a serial executor runs one at a time; a pool stays busy with 2 tasks per worker)
    window = 1 if isinstance(executor, SerialExecutor) else 2 * (os.cpu_count() or 1)
    pending: dict[Future[Any], int] = {}
    queue = iter(todo)
    while True:
        for index in queue:
            pending[executor.submit(execute, scenario, index, seed, tuple(formulations),
                                    cycles, sampling_options, side_information, memory,
                                    tuple(controllers), model_window)] = index
            if len(pending) >= window:
                break
        if not pending:
            break
        finished, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in finished:
            index = pending.pop(future)
            result = future.result()
            if written_by is not None:
                result = {**result, "written_by": written_by}
            atomic_write_json(folder / f"{scenario}-{index:06d}.json", result)
            if progress is not None:
                progress(1)
    import json

    return [json.loads((folder / f"{scenario}-{i:06d}.json").read_text()) for i in range(runs)]


def quantiles(values: list[float]) -> dict[str, float | None]:
    """``{"p50", "p90", "max"}`` of ``values`` (None each when empty)."""
    if not values:
        return {"p50": None, "p90": None, "max": None}
    arr = np.asarray(values, dtype=float)
    return {"p50": float(np.median(arr)), "p90": float(np.percentile(arr, 90)),
            "max": float(arr.max())}


def _audit_group(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The audit counts of a group (cycles and runs whose truth left the certified set)."""
    audited = [r for r in rows if r.get("truth_inside") is not None]
    excursions = [r["audit_excursion_max_m"] for r in audited
                  if r.get("audit_excursion_max_m") is not None]
    cont = [r["audit_continuation_excursion_max_m"] for r in audited
            if r.get("audit_continuation_excursion_max_m") is not None]
    used = [r["audit_radius_used_max"] for r in audited
            if r.get("audit_radius_used_max") is not None]
    cycles = int(sum(r.get("audit_cycles", 0) for r in audited))
    outside = int(sum(r.get("audit_cycles_outside", 0) for r in audited))
    return {
        "audit_runs": len(audited),
        "audit_runs_outside": sum(r["truth_inside"] is False for r in audited),
        "audit_cycles": cycles,
        "audit_cycles_outside": outside,
        "audit_inside_fraction": (1.0 - outside / cycles) if cycles else None,
        "audit_excursion_max_m": max(excursions) if excursions else None,
        "audit_radius_used_max": max(used) if used else None,
        "audit_errors_outside_cycles": int(sum(r.get("audit_errors_outside_cycles", 0)
                                               for r in audited)),
        "audit_continuation_outside": int(sum(r.get("audit_continuation_outside", 0)
                                              for r in audited)),
        "audit_continuation_excursion_max_m": max(cont) if cont else None,
        **_memory_group(rows),
    }


def _memory_group(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Memory counts of a group (null when no run had memory)."""
    out: dict[str, Any] = {}
    for key in ("memory_cycles", "memory_empty_cycles", "model_memory_cycles",
                "model_memory_failed_cycles"):
        values = [r[key] for r in rows if r.get(key) is not None]
        out[key] = int(sum(values)) if values else None
    return out


def aggregate(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows per scenario, error model, controller and formulation (``docs/outputs.md``)."""
    groups: dict[tuple[str, str, str, str], list[dict[str, Any]]] = {}
    for result in results:
        for row in result["results"]:
            key = (row["scenario"], row["error_model"], row["controller"], row["formulation"])
            groups.setdefault(key, []).append(row)
    out = []
    for (scenario, model, controller, formulation), rows in sorted(groups.items()):
        ok = [r for r in rows if r.get("collided") is not None]
        collisions = sum(bool(r["collided"]) for r in ok)
        landed = [r["landing_error"] for r in ok if r.get("landing_error") is not None]
        out.append({
            "scenario": scenario, "error_model": model, "controller": controller,
            "formulation": formulation, "runs": len(rows), "collisions": collisions,
            "collision_rate": collisions / len(ok) if ok else None,
            "errored_runs": len(rows) - len(ok),
            "runs_without_guarantee": sum(r.get("delta_covers_error") is False for r in rows),
            "final_distance": quantiles([r["final_distance"] for r in ok]),
            "landing_error": quantiles(landed),
            "landed_runs": len(landed),
            "not_landed_runs": sum(r.get("landed") is False for r in ok),
            "time_to_land_s": quantiles([r["time_to_land_s"] for r in ok
                                          if r.get("time_to_land_s") is not None]),
            "fallback_cycles": int(sum(r.get("fallback_cycles", 0) for r in ok)),
            "infeasible_cycles": int(sum(r.get("infeasible_cycles", 0) for r in ok)),
            "wall_time_s": float(sum(r.get("wall_time_s", 0.0) for r in ok)),
            "statuses": {s: sum(r.get("status") == s for r in rows)
                         for s in sorted({str(r.get("status")) for r in rows})},
            **_audit_group(ok),
        })
    return out


