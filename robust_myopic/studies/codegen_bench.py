"""Benchmark of the generated C solver against Clarabel on every cycle of a robust run.

For each cycle's problem the formulation is compiled with the export's slots and
linearised at the problem's reference input (the first pass of the decision); on
those same problems:

- ``floor_s``: Clarabel's own setup + solve on the canonical data (the floor of
  :func:`~robust_myopic.studies.bench.clarabel_floor`; preparation untimed);
- ``direct_s``: the package's Clarabel re-solve (lean parameter map + Clarabel);
- ``cvxpy_s``: ``Problem.solve(solver="CLARABEL")`` (cvxpy's whole per-solve chain);
- ``wrapper_s``: the generated solver through its Python wrapper (parameter copy,
  C solve, primal values written back), and ``wrapper_c_s`` the C time it reports;
- ``c_s``: the generated C alone in the timing harness (median of ``repeats``
  solves per cycle, parameters written with ``cpg_update_*`` before each).

Every time is the minimum of ``repeats`` runs in Python (the harness: the median). The
decision's ``u`` from the wrapper and the harness is compared with Clarabel's.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..problem import Problem
from ..solvers import make_formulation
from ..solvers.codegen import MANIFEST, GeneratedSolver
from ..solvers.codegen.harness import parameter_vector, run_harness
from ..solvers.conic import ConicFormulation
from ..solvers.conic.direct import SOLVED, solve_cvxpy, solve_direct
from .bench import clarabel_floor

__all__ = ["CODEGEN_TARGET", "summarize_generated", "time_generated"]

#: The issue's target: generated C solve time <= this × Clarabel's setup + solve (medians).
CODEGEN_TARGET = 0.3


def _best(run: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return min(times)


def time_generated(problems: Sequence[Problem], export: Path, repeats: int = 5
                   ) -> dict[str, list[Any]]:
    """Per-cycle times (s) and ``u`` differences of the export's solver on ``problems``."""
    manifest = json.loads((Path(export) / MANIFEST).read_text())
    gen = GeneratedSolver(export)
    solver = make_formulation(str(manifest["formulation"]))
    assert isinstance(solver, ConicFormulation)
    out: dict[str, list[Any]] = {k: [] for k in (
        "floor_s", "direct_s", "cvxpy_s", "wrapper_s", "wrapper_c_s", "iterations",
        "status", "u_diff_wrapper")}
    vectors, reference_u = [], []
    for problem in problems:
        comp = solver.compile_exact(problem, int(manifest["pair_slots"]))
        solve_direct(comp.program, {})  # builds the lean map (untimed), as every later cycle
        out["floor_s"].append(min(clarabel_floor(comp.problem) for _ in range(repeats)))
        out["direct_s"].append(_best(lambda c=comp: solve_direct(c.program, {}), repeats))
        u_ref = None if comp.u.value is None else np.array(comp.u.value, dtype=float)
        out["cvxpy_s"].append(_best(lambda c=comp: solve_cvxpy(c.problem, "CLARABEL", {}),
                                    repeats))
        found: list[tuple[str, float, int]] = []
        out["wrapper_s"].append(_best(lambda c=comp, f=found: f.append(gen.solve(c.problem)),
                                      repeats))
        status, _, iters = found[-1]
        out["wrapper_c_s"].append(min(f[1] for f in found))
        out["iterations"].append(iters)
        out["status"].append(status)
        solved = status in SOLVED and u_ref is not None
        out["u_diff_wrapper"].append(
            float(np.max(np.abs(np.asarray(comp.u.value) - u_ref))) if solved else None)
        vectors.append(parameter_vector(comp.problem, manifest["parameters"]))
        reference_u.append(u_ref)
    rows = run_harness(Path(export) / "usage", np.array(vectors), repeats=max(repeats, 21))
    out["c_s"] = [r["solve_s"] for r in rows]
    out["c_update_s"] = [r["update_s"] for r in rows]
    out["u_diff_c"] = [None if u is None or r["status"] != 1 else
                       float(np.max(np.abs(np.asarray(r["u"]) - u)))
                       for r, u in zip(rows, reference_u, strict=True)]
    return out


def summarize_generated(per_cycle: dict[str, list[Any]]) -> dict[str, Any]:
    """Medians, ratios to Clarabel's floor and the agreement of one or more runs' cycles."""

    def med(key: str) -> float | None:
        vals = [v for v in per_cycle[key] if v is not None]
        return float(np.median(vals)) if vals else None

    floor = med("floor_s")
    summary: dict[str, Any] = {
        "cycles": len(per_cycle["floor_s"]),
        **{f"{k}_median": med(k) for k in ("floor_s", "direct_s", "cvxpy_s", "wrapper_s",
                                           "wrapper_c_s", "c_s", "c_update_s")},
        "iterations_median": med("iterations"),
        "solved_cycles": int(sum(s in SOLVED for s in per_cycle["status"])),
    }
    for key in ("c_s", "wrapper_s", "wrapper_c_s", "direct_s", "cvxpy_s"):
        value = summary[f"{key}_median"]
        summary[f"{key.removesuffix('_s')}_floor_ratio"] = (
            None if value is None or not floor else value / floor)
    ratios = [c / f for c, f in zip(per_cycle["c_s"], per_cycle["floor_s"], strict=True)]
    summary["c_floor_ratio_per_cycle_median"] = float(np.median(ratios)) if ratios else None
    diffs = [d for d in per_cycle["u_diff_wrapper"] + per_cycle["u_diff_c"] if d is not None]
    summary["u_diff_max"] = max(diffs) if diffs else None
    summary["target_ratio"] = CODEGEN_TARGET
    summary["target_met"] = bool(summary["c_floor_ratio"] is not None
                                 and summary["c_floor_ratio"] <= CODEGEN_TARGET)
    return summary
