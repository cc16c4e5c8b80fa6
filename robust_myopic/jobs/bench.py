"""Job ``robust-myopic bench``: solver timing (see :mod:`robust_myopic.studies.bench`).

Also the truth simulator's cost (``bench.json`` key ``truth``): gravity per point
and ``first_intersection`` per call on the default body and, when the file
exists, on the Nolan et al. (2013) Bennu mesh (``BenchConfig.truth_mesh``, km).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ..errors import InvalidParameterError
from ..plotting import plot_codegen, plot_growth
from ..problem import Problem
from ..sim.plant.shape import load_obj
from ..solvers import check_formulation, formulations_tagged, make_formulation
from ..studies.bench import (
    machine_info,
    matched_sampling_time,
    peak_memory,
    scaling_fit,
    time_conic,
    time_sampling,
    time_truth,
)
from ..studies.instances import InstanceSpec, random_problem
from ..studies.scenarios.asteroid import AsteroidConfig, build_scene, run_asteroid
from ..studies.scenarios.example1 import Example1Config, run_example1
from .common import capture_problems, format_table, write_page, write_summary

__all__ = ["FORMULATIONS", "NOLAN_MESH", "BenchConfig", "bench_job"]

#: Where the Nolan et al. (2013) Bennu mesh (km) lies beside a source checkout (not shipped).
NOLAN_MESH = (Path(__file__).resolve().parents[2].parent / "shared" / "data" / "bennu"
              / "bennu_nolan2013_km.obj")

TRUTH_COLUMNS = (
    "body", "faces", "gravity_single_s_per_point", "gravity_batched_s_per_point",
    "esa_gravity_s_per_point", "first_intersection_s_per_call",
)

#: The formulations timed by default: the exact reference, then every conic formulation.
FORMULATIONS = (*formulations_tagged("exact"), *formulations_tagged("conic"))

TABLE_COLUMNS = (
    "family", "formulation", "decision_median_s", "decision_p95_s", "floor_median_s",
    "decision_floor_ratio", "resolve_overhead_ratio", "compile_s", "wall_median_s",
    "solver_median_s", "overhead_ratio", "speedup_vs_sampling", "decision_ratio_vs_box_socp",
    "cuts_median", "cut_iterations_median", "solves_mean",
)


@dataclass(frozen=True)
class BenchConfig:
    """Sizes of a benchmark run (``quick()`` for the < 60 s configuration)."""

    example1_cycles: int = 40
    asteroid_cycles: int = 30
    repeats: int = 3
    sampling_problems: int = 6
    matched_problems: int = 6
    scaling_instances: int = 3
    inputs: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    states: tuple[int, ...] = (2, 4, 6, 8, 10, 12)
    velocity_samples: tuple[int, ...] = (0, 1, 2, 3, 4)
    obstacles: tuple[int, ...] = (1, 2, 4, 6, 8)
    truth_points: int = 200
    truth_paths: int = 20
    truth_mesh: str | None = str(NOLAN_MESH)
    #: Optional instance families besides ``example1`` and ``asteroid`` (the Nolan one also
    #: needs ``truth_mesh`` to exist).
    families: tuple[str, ...] = ("asteroid_guard", "asteroid_nolan")

    @classmethod
    def quick(cls) -> BenchConfig:
        """A configuration that finishes in well under a minute on 2 cores."""
        return cls(example1_cycles=6, asteroid_cycles=3, repeats=1, sampling_problems=2,
                   matched_problems=1, scaling_instances=1, inputs=(1, 2, 3), states=(2, 6, 12),
                   velocity_samples=(0, 2, 4), obstacles=(1, 4, 8))


def _landing(config: AsteroidConfig) -> list[Problem]:
    """The decision problems of the first cycles of a robust landing (e = 2 m, Δ = 4 m)."""
    scene = build_scene(config)
    return capture_problems(lambda keep: run_asteroid(
        config, scene=scene, controller="robust", error=2.0, delta=4.0, formulation="box-socp",
        on_cycle=keep))


def _family_problems(cfg: BenchConfig) -> dict[str, list[Problem]]:
    """The instance families: Example 1; the asteroid landing as in the paper (no glideslope
    guard: the instance the earlier tables follow), with the default guard, and on the
    Nolan mesh (when its file exists; paper's controller)."""
    ex1 = replace(Example1Config(), cycles=cfg.example1_cycles)
    paper = replace(AsteroidConfig(), cycles=cfg.asteroid_cycles, approach_guard=None)
    families = {
        "example1": capture_problems(lambda keep: run_example1(
            ex1, controller="robust", error=1.5, delta=2.25, formulation="box-socp",
            on_cycle=keep)),
        "asteroid": _landing(paper),
    }
    if "asteroid_guard" in cfg.families:
        families["asteroid_guard"] = _landing(replace(paper, approach_guard=(2.0, 1.0, 4.0)))
    if "asteroid_nolan" in cfg.families and cfg.truth_mesh and Path(cfg.truth_mesh).is_file():
        families["asteroid_nolan"] = _landing(replace(paper, shape_path=str(cfg.truth_mesh),
                                                      shape_units="km"))
    return families


def _scaling_specs(cfg: BenchConfig) -> dict[str, list[tuple[int, InstanceSpec]]]:
    return {
        "inputs": [(m, InstanceSpec(m=m, set_kind="box", uncertain_velocity=False))
                   for m in cfg.inputs],
        "states": [(n, InstanceSpec(n_states=n)) for n in cfg.states],
        "uncertain": [(2 + 2 * k, InstanceSpec(set_kind="box", velocity_samples=k))
                      for k in cfg.velocity_samples],
        "obstacles": [(k, InstanceSpec(set_kind="box", uncertain_velocity=False, obstacles=k))
                      for k in cfg.obstacles],
    }


def _family_results(cfg: BenchConfig, families: dict[str, list[Problem]],
                    formulations: Sequence[str], bar: Any) -> dict[str, dict[str, Any]]:
    """Per-cycle timings of each formulation on the Example 1 and asteroid cycles."""
    exact = [f for f in formulations if f in formulations_tagged("exact")]
    conic = [f for f in formulations if f not in exact]
    results: dict[str, dict[str, Any]] = {}
    for family, problems in families.items():
        results[family] = {}
        for name in conic:
            results[family][name] = time_conic(name, problems, cfg.repeats).summary()
            bar.update()
        for name in exact:
            picks = problems[:: max(1, len(problems) // cfg.sampling_problems)]
            results[family][name] = time_sampling(picks[: cfg.sampling_problems]).summary()
            results[family][name]["speedup_vs_sampling"] = None
            bar.update()
        matched = [matched_sampling_time(p) for p in
                   problems[:: max(1, len(problems) // cfg.matched_problems)]
                   [: cfg.matched_problems]]
        matched_time = float(np.median([m["time_s"] for m in matched]))
        for name in conic:
            dec = results[family][name]["decision_median_s"]
            results[family][name]["speedup_vs_sampling"] = matched_time / dec if dec else None
        results[family]["_matched_sampling"] = {
            "time_median_s": matched_time, "budgets": [m["budget"] for m in matched],
        }
        bar.update()
    for family_rows in results.values():  # every formulation's decision against box-socp's
        base = family_rows.get("box-socp", {}).get("decision_median_s")
        for name, row in family_rows.items():
            if not name.startswith("_") and name in conic:
                mine = row.get("decision_median_s")
                row["decision_ratio_vs_box_socp"] = mine / base if mine and base else None
    for family in ("asteroid_guard", "asteroid_nolan"):
        for name, row in results.get(family, {}).items():
            base = results["asteroid"].get(name, {}).get("decision_median_s")
            mine = row.get("decision_median_s")
            if not name.startswith("_"):
                row["decision_ratio_vs_asteroid"] = mine / base if mine and base else None
    return results


def _scaling_results(cfg: BenchConfig, specs: dict[str, Any], formulations: Sequence[str],
                     bar: Any) -> dict[str, dict[str, Any]]:
    """Latency growth with the problem size, per family and formulation, with fitted slopes."""
    exact = [f for f in formulations if f in formulations_tagged("exact")]
    scaling: dict[str, dict[str, Any]] = {}
    for family, items in specs.items():
        per: dict[str, dict[str, list[float]]] = {f: {"sizes": [], "times": []}
                                                   for f in formulations}
        for size, spec in items:
            problems = [random_problem(1000 * size + i, spec) for i in range(cfg.scaling_instances)]
            for name in formulations:
                t = (time_sampling(problems[:1]) if name in exact
                     else time_conic(name, problems, cfg.repeats)).summary()
                per[name]["sizes"].append(size)
                per[name]["times"].append(float(t["wall_median_s"] or np.nan))
            bar.update()
        scaling[family] = {
            name: {"sizes": v["sizes"], "wall_median_s": v["times"],
                   **scaling_fit(v["sizes"], v["times"])}
            for name, v in per.items()
        }
    return scaling


def _truth_results(cfg: BenchConfig) -> dict[str, dict[str, Any]]:
    """The truth simulator's cost on the default body and, if its file exists, the Nolan mesh."""
    default = build_scene(AsteroidConfig()).shape
    truth = {"default": time_truth(default, cfg.truth_points, cfg.truth_paths, cfg.repeats)}
    if cfg.truth_mesh and Path(cfg.truth_mesh).is_file():
        truth["nolan"] = time_truth(load_obj(cfg.truth_mesh, "km"), cfg.truth_points,
                                    cfg.truth_paths, cfg.repeats)
    return truth


def _write_bench(out: Path, parameters: dict[str, Any], body: dict[str, Any],
                 echo: bool) -> None:
    """``bench.json``, ``bench.md`` (latency and growth tables) and ``bench_growth.png``."""
    results, scaling = body["results"], body["scaling"]
    rows = [{"family": fam, "formulation": name, **vals}
            for fam, per_f in results.items() for name, vals in per_f.items()
            if not name.startswith("_")]
    write_summary(out, "bench.json", "bench", parameters, body)
    table = format_table(rows, TABLE_COLUMNS)
    fits = format_table(
        [{"family": fam, "formulation": name, "exponent": v["exponent"],
          "exp_rate": v["exp_rate"]} for fam, per_f in scaling.items()
         for name, v in per_f.items()],
        ("family", "formulation", "exponent", "exp_rate"),
    )
    truth = format_table(list(body.get("truth", {}).values()), TRUTH_COLUMNS)
    write_page(out, "bench.md", table + "\n\n" + fits + "\n\n" + truth)
    plot_growth(scaling, out / "bench_growth.png")
    if echo:
        print(table)
        print()
        print(fits)
        print()
        print(truth)
        print(f"wrote {out / 'bench.json'}, bench.md and bench_growth.png")


CODEGEN_COLUMNS = (
    "run", "cycles", "floor_s_median", "c_s_median", "c_floor_ratio", "wrapper_s_median",
    "wrapper_floor_ratio", "direct_s_median", "cvxpy_s_median", "cvxpy_floor_ratio",
    "u_diff_max", "target_met",
)


def _codegen_problems(scenario: str, cycles: int | None) -> list[Problem]:
    """Every cycle of a robust run with the exports' controller (box-socp)."""
    if scenario == "example1":
        cfg1 = Example1Config() if cycles is None else replace(Example1Config(), cycles=cycles)
        return capture_problems(lambda keep: run_example1(
            cfg1, controller="robust", error=1.5, delta=2.25, formulation="box-socp",
            on_cycle=keep))
    cfg = AsteroidConfig() if cycles is None else replace(AsteroidConfig(), cycles=cycles)
    return _landing(cfg)


def codegen_section(directory: Path, quick: bool = False,
                    echo: bool = True) -> dict[str, Any]:
    """The generated solver against Clarabel on every cycle of a robust Example 1 run and a
    robust landing (exports in ``directory/{example1,asteroid}``, made when missing)."""
    from ..studies.codegen_bench import summarize_generated, time_generated
    from .export import export_job

    per_run: dict[str, dict[str, list[Any]]] = {}
    for scenario in ("example1", "asteroid"):
        export = Path(directory) / scenario
        if not (export / "export.json").is_file():
            export_job(export, scenario=scenario, formulation="box-socp")
        cycles = (6 if scenario == "example1" else 3) if quick else None
        per_run[scenario] = time_generated(_codegen_problems(scenario, cycles), export,
                                           repeats=3 if quick else 5)
    pooled = {k: per_run["example1"][k] + per_run["asteroid"][k] for k in per_run["example1"]}
    section = {name: summarize_generated(v) for name, v in per_run.items()}
    section["pooled"] = summarize_generated(pooled)
    section["per_cycle"] = per_run
    section["exports"] = {name: str(Path(directory) / name) for name in per_run}
    if echo:
        print(codegen_table(section))
    return section


def codegen_table(section: dict[str, Any]) -> str:
    """The generated-solver table (one row per run and the pooled row) of ``codegen_section``."""
    return format_table([{"run": k, **section[k]} for k in ("example1", "asteroid", "pooled")],
                        CODEGEN_COLUMNS)


def bench_job(
    out: Path, *, quick: bool = False, formulations: Sequence[str] = FORMULATIONS,
    config: BenchConfig | None = None, echo: bool = True, codegen: Path | None = None,
    only_codegen: bool = False,
) -> dict[str, Any]:
    """Run the benchmarks and write ``out/bench.json``, ``bench.md`` and ``bench_growth.png``.

    With ``codegen`` (a folder) also the generated C solver (``bench.json`` key
    ``codegen``, figure ``bench_codegen.png``); ``only_codegen`` runs only that section.
    """
    for f in formulations:
        check_formulation(f)
    cfg = config or (BenchConfig.quick() if quick else BenchConfig())
    out = Path(out)
    if only_codegen and codegen is None:
        raise InvalidParameterError("only_codegen needs codegen (the exports' folder); pass "
                                    "--codegen DIR")
    generated = None if codegen is None else codegen_section(codegen, quick, echo)
    if only_codegen:
        assert generated is not None
        parameters = {"quick": quick, "codegen": str(codegen), "machine": machine_info()}
        body = {"codegen": generated, "figures": ["bench_codegen.png"],
                "machine": machine_info()}
        write_summary(out, "bench.json", "bench", parameters, body)
        write_page(out, "bench.md", codegen_table(generated))
        plot_codegen(generated, out / "bench_codegen.png")
        if echo:
            print(f"wrote {out / 'bench.json'}, bench.md and bench_codegen.png")
        return {"command": "bench", "parameters": parameters, **body}
    families = _family_problems(cfg)
    specs = _scaling_specs(cfg)
    steps = len(families) * (len(formulations) + 1) + sum(len(v) for v in specs.values())
    with tqdm(total=steps, desc="bench", disable=not echo, leave=False) as bar:
        results = _family_results(cfg, families, formulations, bar)
        scaling = _scaling_results(cfg, specs, formulations, bar)
    probe = families["asteroid"][-1]
    for name in formulations:
        solver = make_formulation(name)
        solver.solve(probe)
        results["asteroid"].setdefault(name, {})["peak_memory_bytes"] = peak_memory(
            partial(solver.solve, probe))
    parameters = {"quick": quick, "formulations": list(formulations), **cfg.__dict__,
                  "machine": machine_info()}
    body = {"results": results, "scaling": scaling, "figures": ["bench_growth.png"],
            "machine": machine_info(), "truth": _truth_results(cfg)}
    if generated is not None:
        parameters["codegen"] = str(codegen)
        body["codegen"] = generated
        body["figures"] = ["bench_growth.png", "bench_codegen.png"]
        plot_codegen(generated, out / "bench_codegen.png")
    _write_bench(out, parameters, body, echo)
    return {"command": "bench", "parameters": parameters, **body}
