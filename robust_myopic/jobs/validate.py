"""Job ``robust-myopic validate``: conic formulations versus the exact solver."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from .._validate import positive_float, positive_int
from ..errors import InvalidParameterError
from ..plotting import plot_validation
from ..problem import Problem
from ..sim.simulate import CycleEvent
from ..solvers import formulations_tagged
from ..studies.instances import InstanceSpec, random_problem, squashed_problem
from ..studies.scenarios.asteroid import AsteroidConfig, build_scene, run_asteroid
from ..studies.scenarios.example1 import Example1Config, run_example1
from ..studies.validation import InstanceResult, summarize, validate_problems
from .common import format_table, write_page, write_summary

__all__ = ["CONIC", "LANDING_COLUMNS", "TABLE_COLUMNS", "asteroid_problems",
           "random_landing_problems", "validate_job"]

#: The conic formulations validated by default.
#: The formulations validated by default: every conic formulation of the registry.
CONIC = formulations_tagged("conic")

TABLE_COLUMNS = (
    "formulation", "instances", "conservative_fraction", "unsafe_count", "infeasible_count",
    "gap_median", "gap_p95", "gap_max", "wall_time_median_s",
)

#: Columns of the landing family's table (printed and in ``validation.md`` when it is run).
LANDING_COLUMNS = (
    "formulation", "touchdown_instances", "touchdown_conservative_fraction",
    "touchdown_certified_conservative_fraction", "touchdown_gap_median", "touchdown_gap_p95",
    "touchdown_error_median_m", "touchdown_bound_median_m", "touchdown_bound_excess_p95_m",
)


def example1_problems(
    errors: Sequence[float], cycles: int | None, delta_ratio: float = 1.5
) -> list[tuple[str, int, Problem]]:
    """Every cycle's problem of Example 1 runs (box-socp drives the simulation).

    Error 0 is the nominal perfect-observation run; ``e > 0`` the robust run
    with ``Δ = delta_ratio * e`` under a constant error.
    """
    cfg = Example1Config() if cycles is None else replace(Example1Config(), cycles=cycles)
    captured: list[tuple[str, int, Problem]] = []

    def keep(event: CycleEvent) -> None:
        assert event.controller.last_problem is not None
        captured.append((f"example1:e={err:g}", len(captured), event.controller.last_problem))

    for err in errors:
        if err == 0:
            run_example1(cfg, controller="nominal", formulation="box-socp", on_cycle=keep)
        else:
            run_example1(cfg, controller="robust", error=err, delta=delta_ratio * err,
                         formulation="box-socp", on_cycle=keep)
    return captured


def asteroid_problems(
    errors: Sequence[float], delta_ratio: float = 2.0
) -> list[tuple[str, int, Problem]]:
    """Every cycle's problem of robust default-body landings (box-socp drives), a constant
    error ``e`` on z and ``Δ = delta_ratio * e``."""
    cfg = AsteroidConfig()
    scene = build_scene(cfg)
    captured: list[tuple[str, int, Problem]] = []
    for err in errors:

        def keep(event: CycleEvent, err: float = err) -> None:
            assert event.controller.last_problem is not None
            captured.append((f"asteroid:e={err:g}", len(captured),
                             event.controller.last_problem))

        run_asteroid(cfg, scene=scene, controller="robust", error=err, delta=delta_ratio * err,
                     formulation="box-socp", on_cycle=keep)
    return captured


def random_landing_problems(count: int, seed: int = 0) -> list[tuple[str, int, Problem]]:
    """Seeded random landing problems on the default body: a robust controller's first
    decision from a random state near the site (lateral 8–80 m, 12–60 m above its plane,
    speed <= 0.5 m/s), a constant error ``e ~ U(1, 4)`` m on z and ``Δ = 2e``."""
    base = AsteroidConfig(cycles=1)
    scene = build_scene(base)
    n = scene.site_normal
    e1 = np.cross(n, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    out: list[tuple[str, int, Problem]] = []
    for i in range(count):
        rng = np.random.default_rng((seed, 13, i))
        ang, ell = rng.uniform(0, 2 * np.pi), rng.uniform(8.0, 80.0)
        r0 = scene.target + ell * (np.cos(ang) * e1 + np.sin(ang) * e2) \
            + rng.uniform(12.0, 60.0) * n
        v0 = rng.normal(size=3)
        v0 *= rng.uniform(0.0, 0.5) / np.linalg.norm(v0)
        cfg = replace(base, r0=tuple(r0.tolist()), v0=tuple(v0.tolist()))
        err = float(rng.uniform(1.0, 4.0))
        kept: list[Problem] = []

        def keep(event: CycleEvent, kept: list[Problem] = kept) -> None:
            assert event.controller.last_problem is not None
            kept.append(event.controller.last_problem)

        run_asteroid(cfg, scene=replace(scene, r0=r0), controller="robust", error=err,
                     delta=2 * err, formulation="box-socp", on_cycle=keep)
        out.extend(("landing:random", i, p) for p in kept[:1])
    return out


def _check_conic(formulations: Sequence[str]) -> None:
    """Raise InvalidParameterError unless every formulation is a conic one."""
    for f in formulations:
        if f not in formulations_tagged("conic"):
            raise InvalidParameterError(
                f"formulations must be conic formulations among {list(CONIC)}, got {f!r}"
            )


def _collect_problems(
    n: int, seed: int, example1_errors: Sequence[float], example1_cycles: int | None,
    landing_errors: Sequence[float], landing_instances: int, model_error_instances: int = 0,
    squashed_instances: int = 0,
) -> tuple[list[tuple[str, int, Problem]], list[float]]:
    """The validated problems (random, model-error, squashed-probe, Example 1, landing family)
    and the checked landing errors."""
    problems: list[tuple[str, int, Problem]] = [
        ("random", i, random_problem(seed + i)) for i in range(n)
    ]
    spec = InstanceSpec(side_information=True)
    problems += [("model-error", i, random_problem(seed + 100_000 + i, spec))
                 for i in range(positive_int(model_error_instances, "model_error_instances",
                                             minimum=0))]
    problems += [("squashed", i, squashed_problem(seed + 200_000 + i, i))
                 for i in range(positive_int(squashed_instances, "squashed_instances",
                                             minimum=0))]
    problems += example1_problems(example1_errors, example1_cycles)
    errs = [positive_float(e, "landing_errors") for e in landing_errors]
    problems += asteroid_problems(errs)
    problems += random_landing_problems(positive_int(landing_instances, "landing_instances",
                                               minimum=0), seed)
    return problems, errs


def _sections(results: list[InstanceResult]) -> dict[str, list[InstanceResult]]:
    """The results by section of ``validation.json`` (``"all"``, then each source family)."""
    return {
        "all": results,
        "random": [r for r in results if r.source == "random"],
        "model-error": [r for r in results if r.source == "model-error"],
        "squashed": [r for r in results if r.source == "squashed"],
        "example1": [r for r in results if r.source.startswith("example1")],
        "landing": [r for r in results if r.source.startswith(("asteroid", "landing"))],
    }


def _write_table(out: Path, rows: list[dict[str, Any]], figures: dict[str, Any],
                 formulations: Sequence[str], landing_family: bool) -> str:
    """Write ``out/validation.md`` (the landing family's table too if it ran); return its text."""
    table = format_table(rows, TABLE_COLUMNS)
    if landing_family:
        landing = [{"formulation": f, **figures["landing"][f]} for f in formulations]
        table += "\n\nlanding family (per-trajectory touchdown)\n" + format_table(
            landing, LANDING_COLUMNS)
    write_page(out, "validation.md", table)
    return table


def validate_job(
    out: Path,
    *,
    instances: int = 200,
    seed: int = 0,
    formulations: Sequence[str] = CONIC,
    example1_errors: Sequence[float] = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5),
    example1_cycles: int | None = None,
    landing_errors: Sequence[float] = (2.0, 4.0),
    landing_instances: int = 20,
    solver: str | None = None,
    echo: bool = True,
    codegen_dir: Path | None = None,
    model_error_instances: int = 50,
    squashed_instances: int = 50,
) -> dict[str, Any]:
    """Validate conic formulations on random instances, Example 1 cycles and landings.

    With ``solver="CODEGEN"`` and ``codegen_dir`` (an export), the formulation's main
    problem is solved by the generated C solver; every validated problem must then have
    the export's structure (e.g. ``instances=0`` and only the exported scenario's runs).

    The landing family: every cycle of robust default-body landings with the
    errors ``landing_errors`` (Δ = 2e) and ``landing_instances`` seeded random
    landing problems; for these the per-trajectory touchdown columns are filled
    (:mod:`robust_myopic.studies.validation`). The robust landings carry the lander's side
    information (their flown path inflated by the model-error radius), and
    ``model_error_instances`` random instances with random side information form the
    model-error family (source ``"model-error"``): every formulation must be conservative
    and safe against the inflated set. ``squashed_instances`` random box-set instances whose
    probes are a simplex squashed to condition number 10 or 30 (in turn) and rotated
    (:func:`~robust_myopic.studies.instances.squashed_problem`) form the squashed-probe
    family (source ``"squashed"``): the learned model's uncertainty is elongated and the
    previous decision's basin is often not the best.

    Writes ``out/validation.json``, ``out/validation.md`` and
    ``out/validation.png``; returns the summary dictionary.
    """
    n = positive_int(instances, "instances", minimum=0)
    positive_int(squashed_instances, "squashed_instances", minimum=0)
    _check_conic(formulations)
    out = Path(out)
    problems, errs = _collect_problems(n, seed, example1_errors, example1_cycles,
                                       landing_errors, landing_instances,
                                       model_error_instances, squashed_instances)
    with tqdm(total=len(problems), desc="validate", disable=not echo, leave=False) as bar:
        options = None if codegen_dir is None else {"codegen_dir": str(codegen_dir)}
        results = validate_problems(problems, formulations, solver=solver, progress=bar.update,
                                    options=options)
    sections = _sections(results)
    figures = {key: summarize(rows, formulations) for key, rows in sections.items()}
    rows = [{"formulation": f, **figures["all"][f]} for f in formulations]
    parameters = {
        "instances": n, "seed": seed, "formulations": list(formulations),
        "example1_errors": list(example1_errors), "example1_cycles": example1_cycles,
        "landing_errors": errs, "landing_delta_ratio": 2.0,
        "landing_instances": landing_instances,
        "model_error_instances": model_error_instances,
        "squashed_instances": squashed_instances,
        "solver": solver or "CLARABEL", "conservative_rtol": 1e-6,
        "codegen_dir": None if codegen_dir is None else str(codegen_dir),
    }
    body = {
        "formulations": figures["all"],
        "by_source": {k: v for k, v in figures.items() if k != "all"},
        "problems": len(results),
        "reference_infeasible": int(sum(not np.isfinite(r.reference_value) for r in results)),
        "instances_detail": [r.to_dict() for r in results],
        "figures": ["validation.png"],
    }
    write_summary(out, "validation.json", "validate", parameters, body)
    table = _write_table(out, rows, figures, formulations, bool(sections["landing"]))
    plot_validation(results, formulations, out / "validation.png")
    if echo:
        print(table)
        print(f"wrote {out / 'validation.json'}, validation.md and validation.png")
    return {"command": "validate", "parameters": parameters, **body}
