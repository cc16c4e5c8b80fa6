"""Job ``robust-myopic campaign``: Monte Carlo campaigns (:mod:`robust_myopic.studies.campaign`)."""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from .._validate import positive_int
from ..errors import InvalidParameterError
from ..solvers import check_formulation
from ..solvers.exact.sampling import SamplingSolver
from ..studies.campaign import SCENARIOS, aggregate, finished_runs, run_campaign, throughput
from ..studies.executors import make_executor, thread_share
from ..studies.theory import theorem1_check
from .common import format_table, write_page, write_summary
from .provenance import git_commit

__all__ = ["TABLE_COLUMNS", "campaign_job"]

TABLE_COLUMNS = ("scenario", "error_model", "controller", "formulation", "runs", "collisions",
                 "collision_rate", "landed_runs", "not_landed_runs", "fallback_cycles",
                 "infeasible_cycles", "audit_runs_outside", "audit_cycles_outside",
                 "wall_time_s", "final_distance_p50_m", "final_distance_p90_m",
                 "final_distance_max_m", "landing_error_p90_m", "landing_error_max_m")


def _table_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The groups with their distance quantiles flattened for the table (m)."""
    flat = []
    for row in rows:
        extra = {f"{key}_{q}_m": (row.get(key) or {}).get(q)
                 for key in ("final_distance", "landing_error") for q in ("p50", "p90", "max")}
        flat.append({**row, **extra})
    return flat




def _warn_lost(rows: list[dict[str, Any]], body: dict[str, Any], echo: bool) -> None:
    """Say when robust runs had observation errors outside their set."""
    lost = sum(g["runs_without_guarantee"] for g in rows)
    if lost:
        body["warnings"] = [f"{lost} robust runs had observation errors outside their "
                            "uncertainty set: the paper's guarantee does not apply to them"]
        if echo:
            print(f"warning: {body['warnings'][0]}", file=sys.stderr)


def _resumed_note(results: list[dict[str, Any]], resumed: int, n: int) -> str | None:
    """Say how many runs were read from disk and which commits wrote them (None: none was)."""
    if not resumed:
        return None
    counts = Counter(str((r.get("written_by") or {}).get("commit") or "not recorded")[:12]
                     for r in results)
    by = ", ".join(f"{count} by {commit}" for commit, count in counts.most_common())
    return (f"{resumed} of {n} runs were read from the run files already in the folder "
            f"(written by earlier invocations); the run files' commits: {by}")


def _checked_controllers(controllers: Sequence[str]) -> tuple[str, ...]:
    """The controllers to run, checked (the error names the fix)."""
    chosen = tuple(controllers)
    if not chosen or any(c not in ("nominal", "robust") for c in chosen) or (
            len(set(chosen)) != len(chosen)):
        raise InvalidParameterError(
            f"controllers must be distinct names among ['nominal', 'robust'], got "
            f"{list(chosen)}; e.g. --controllers robust")
    return chosen


def campaign_job(
    out: Path,
    *,
    scenario: str,
    runs: int,
    seed: int = 0,
    formulations: Sequence[str] = ("box-socp",),
    executor: str = "process",
    scheduler: str | None = None,
    workers: int | None = None,
    cycles: int | None = None,
    theorem1_runs: int = 0,
    sampling_options: dict[str, Any] | None = None,
    side_information: bool = True,
    memory: bool | None = None,
    model_window: int = 1,
    controllers: Sequence[str] = ("nominal", "robust"),
    echo: bool = True,
) -> dict[str, Any]:
    """Run or resume a campaign and write ``out/campaign.json`` and ``out/campaign.md``."""
    if scenario not in SCENARIOS:
        raise InvalidParameterError(
            f"unknown scenario {scenario!r}; valid scenarios are {list(SCENARIOS)}"
        )
    n = positive_int(runs, "runs")
    window = positive_int(model_window, "model_window")
    chosen = _checked_controllers(controllers)
    for f in formulations:
        check_formulation(f)
    if sampling_options:
        SamplingSolver(sampling_options)  # validate before any run starts
    out = Path(out)
    resumed = finished_runs(out, scenario, n)
    started = time.perf_counter()
    with tqdm(total=n, desc=f"campaign {scenario}", disable=not echo, leave=False) as bar, \
            make_executor(executor, workers, scheduler) as pool:
        results = run_campaign(scenario, n, seed=seed, formulations=formulations,
                               executor=pool, out=out, cycles=cycles, progress=bar.update,
                               sampling_options=sampling_options,
                               side_information=side_information, memory=memory,
                               model_window=window, controllers=chosen,
                               written_by=git_commit())
    wall = time.perf_counter() - started
    rows = aggregate(results)
    n_workers = 1 if executor == "serial" else (workers or os.cpu_count() or 1)
    body: dict[str, Any] = {
        "groups": rows,
        "throughput": throughput(results, n - resumed, wall, n_workers),
        "runs": [r["spec"] for r in results],
        "run_results": [row for r in results for row in r["results"]],
    }
    if theorem1_runs and scenario == "example1":
        body["theorem1"] = theorem1_check(runs=theorem1_runs, seed=seed)
    parameters = {"scenario": scenario, "runs": n, "seed": seed,
                  "formulations": list(formulations), "executor": executor,
                  "scheduler": scheduler, "cycles": cycles, "theorem1_runs": theorem1_runs,
                  "sampling_options": sampling_options or {},
                  "side_information": bool(side_information), "memory": memory,
                  "model_window": window,
                  "controllers": list(chosen),
                  "blas_threads_per_worker": (None if executor == "serial" else
                                              thread_share(n_workers))}
    _warn_lost(rows, body, echo)
    write_summary(out, "campaign.json", "campaign", parameters, body)
    table = format_table(_table_rows(rows), TABLE_COLUMNS)
    note = _resumed_note(results, resumed, n)
    write_page(out, "campaign.md", table, note)
    if echo:
        print(table)
        rate = body["throughput"]["runs_per_minute_per_core"]
        if rate is not None:
            print(f"{n - resumed} runs in {wall:.1f} s on {n_workers} workers: "
                  f"{rate:.2f} runs per minute per core")
        print(f"wrote {out / 'campaign.json'} and campaign.md")
    return {"command": "campaign", "parameters": parameters, **body}
