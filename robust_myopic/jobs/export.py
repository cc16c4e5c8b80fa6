"""Job ``robust-myopic export``: a controller's conic decision as library-free C.

Builds the scenario's controller, takes its first decision problem, compiles the
formulation with a fixed number of robust half-space slots (default every row, so
every later cycle fits), generates the C solver with cvxpygen / qocogen, builds its
Python wrapper and the C usage example, checks the example's decision against
Clarabel's on the same instance, and writes ``DIR/export.json``.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import cvxpy as cp
import numpy as np

from .._validate import FloatArray, positive_float
from ..errors import CodegenError, InvalidParameterError
from ..problem import Problem
from ..solvers import check_formulation, make_formulation
from ..solvers.codegen import MANIFEST, check_exportable
from ..solvers.codegen.backend import DEFAULT_SETTINGS, leaf_table
from ..solvers.codegen.generate import generate_solver, library_flags
from ..solvers.codegen.harness import (
    build_programs,
    memory_sizes,
    parameter_vector,
    run_example,
    write_programs,
)
from ..solvers.conic import ConicFormulation
from ..solvers.conic.compiled import Compiled
from ..solvers.conic.direct import SOLVED, solve_cvxpy
from ..studies.scenarios.asteroid import AsteroidConfig, build_scene, run_asteroid
from ..studies.scenarios.example1 import Example1Config, run_example1
from .common import capture_problems, format_table, write_page, write_summary

__all__ = ["NOT_EXPORTED", "export_job", "first_problem"]

#: The host code a flight port of the decision needs besides the generated solver.
NOT_EXPORTED = (
    "probing and learning (robust_myopic.learning: the affine derivative from m+1 probes, "
    "and its consistent set under the observation bound)",
    "prediction (robust_myopic.prediction: the check points c(u) + E(u) z)",
    "the robust half-space rows (robust_myopic.solvers.conic.rows.pair_rows and "
    "solvers/exact/separation.py: separating half-spaces, pruning, slot filling)",
    "parameter folding (solvers/conic/parameters.py: TargetBlock.assign, "
    "HalfspaceBlock.assign_rows)",
    "certification (ConicFormulation.certified_terms: the numpy value and the every-row "
    "safety check of the returned u)",
    "the passes and starts loop, and the fallback programs (solvers/conic/fallback.py: "
    "least violation, elastic, max clearance), which the host solves with Clarabel",
)


def first_problem(scenario: str, controller: str, delta: float | None,
                  formulation: str) -> Problem:
    """The first decision problem of ``scenario``'s ``controller`` (one closed-loop cycle)."""
    error = 0.0 if controller == "nominal" else float(delta or 0.0) / 2.0
    if scenario == "example1":
        cfg1 = replace(Example1Config(), cycles=1)
        return capture_problems(lambda keep: run_example1(
            cfg1, controller=controller, error=error, delta=delta, formulation=formulation,
            on_cycle=keep))[0]
    cfg = replace(AsteroidConfig(), cycles=1)
    return capture_problems(lambda keep: run_asteroid(
        cfg, scene=build_scene(cfg), controller=controller, error=error, delta=delta,
        formulation=formulation, on_cycle=keep))[0]


def _cones(problem: cp.Problem) -> dict[str, Any]:
    """Sizes of the conic program QOCO solves (cvxpy's QOCO canonicalisation)."""
    data, _, _ = problem.get_problem_data(cp.QOCO)
    dims = data["dims"]
    return {"variables": int(data["A"].shape[1]) if data.get("A") is not None else None,
            "equalities": int(dims.zero), "nonnegative": int(dims.nonneg),
            "second_order": [int(q) for q in dims.soc], "psd": [int(s) for s in dims.psd]}


def _checked_delta(scenario: str, formulation: str, controller: str, delta: float | None,
                   march: str) -> float | None:
    """The arguments of :func:`export_job` checked; the robust controller's Δ (or its default)."""
    if scenario not in ("example1", "asteroid"):
        raise InvalidParameterError(
            f"scenario must be 'example1' or 'asteroid', got {scenario!r}")
    if controller not in ("robust", "nominal"):
        raise InvalidParameterError(
            f"controller must be 'robust' or 'nominal', got {controller!r}")
    check_exportable(check_formulation(formulation))
    library_flags(march)
    if controller == "robust":
        delta = positive_float(2.0 if scenario == "example1" and delta is None else
                               4.0 if delta is None else delta, "delta")
    elif delta is not None:
        raise InvalidParameterError("delta is for the robust controller; drop it for nominal")
    return delta


def _clarabel_u(comp: Compiled) -> FloatArray:
    """Clarabel's decision on the exported instance (the reference of the C example's)."""
    status, _, _ = solve_cvxpy(comp.problem, "CLARABEL", {})
    u_clarabel = None if comp.u.value is None else np.asarray(comp.u.value, dtype=float)
    if status not in SOLVED or u_clarabel is None:
        raise CodegenError(f"Clarabel did not solve the exported instance ({status})")
    return u_clarabel


def _export_table(body: dict[str, Any]) -> str:
    """The export's summary row (from ``export.json``'s ``body``) as a Markdown table."""
    example = body["example"]
    return format_table([{"scenario": body["scenario"], "formulation": body["formulation"],
                         "controller": body["controller"], "slots": body["pair_slots"],
                         "parameters": body["parameter_values"],
                         "c_kB": body["code"]["c_bytes"] / 1e3,
                         "build_s": body["build_time_s"]["total"],
                         "c_solve_ms": example["solve_time_s"] * 1e3,
                         "u_diff": example["max_abs_diff_u"]}],
                       ["scenario", "formulation", "controller", "slots", "parameters", "c_kB",
                        "build_s", "c_solve_ms", "u_diff"])


def export_job(
    out: Path, scenario: str, formulation: str, controller: str = "robust",
    delta: float | None = None, slots: int | None = None, march: str = "portable",
) -> dict[str, Any]:
    """Generate, build and check the C solver of one controller; write ``out/export.json``.

    Parameters
    ----------
    out : path
        Export directory (``export.json``, ``solver/``, ``usage/``).
    scenario : {"example1", "asteroid"}
    formulation : str
        An SOCP formulation (:data:`~robust_myopic.solvers.codegen.EXPORTABLE`).
    controller : {"robust", "nominal"}
    delta : float, optional
        Observation-error bound Δ of the robust controller (default 2 for Example 1,
        4 for the asteroid). Any Δ > 0 gives the same problem structure, so one robust
        export serves every Δ.
    slots : int, optional
        Robust half-space slots of the generated problem (default: every row).
    march : {"portable", "native"}, optional
        Instruction set of the C library (:data:`~robust_myopic.solvers.codegen.generate.MARCH`):
        ``"portable"`` (default) runs, with the same results, on every machine of the
        architecture; ``"native"`` uses the build machine's vector instructions.

    Raises
    ------
    CodegenError
        ``ellipsoid-sdp`` / ``sampling``, or the extra or a compiler is missing.
    InvalidParameterError
        Unknown scenario or controller, Δ <= 0, slots out of range, unknown ``march``.
    """
    delta = _checked_delta(scenario, formulation, controller, delta, march)
    out = Path(out)
    start = time.perf_counter()
    problem = first_problem(scenario, controller, delta, formulation)
    solver = make_formulation(formulation)
    assert isinstance(solver, ConicFormulation)
    comp = solver.compile_exact(problem, slots)
    info = generate_solver(comp.problem, out, f"{scenario}:{formulation}:{controller}", march)
    parameters = leaf_table(comp.problem.parameters())
    values = parameter_vector(comp.problem, parameters)
    usage = write_programs(out, parameters, problem.n_inputs, values)
    programs_s = build_programs(usage)
    example = run_example(usage)
    u_clarabel = _clarabel_u(comp)
    diff = float(np.max(np.abs(np.asarray(example["u"]) - u_clarabel)))
    st = comp.structure
    body = {
        "formulation": formulation, "scenario": scenario, "controller": controller,
        "delta": delta, "solver": "QOCOGEN", "module": info["module"],
        "settings": dict(DEFAULT_SETTINGS), "march": march,
        "pair_slots": int(comp.pair_slots), "total_rows": int(st.n_checks * st.pieces),
        "n_inputs": int(st.m), "uncertain_scalars": int(sum(st.blocks)),
        "parameters": parameters, "parameter_values": int(values.size),
        "variables": leaf_table(comp.problem.variables()),
        "cones": _cones(comp.problem),
        "code": {k: info[k] for k in ("c_bytes", "solver_code_bytes", "files")},
        "memory": memory_sizes(usage / "example"),
        "build_time_s": {"generate": info["generate_s"], "wrapper": info["build_s"],
                         "c_programs": programs_s, "total": time.perf_counter() - start},
        "example": {**example, "u_clarabel": u_clarabel.tolist(), "max_abs_diff_u": diff},
        "not_exported": list(NOT_EXPORTED),
    }
    write_summary(out, MANIFEST, "export", {"scenario": scenario, "formulation": formulation,
                                           "controller": controller, "delta": delta,
                                           "slots": slots, "march": march}, body)
    table = _export_table(body)
    write_page(out, "export.md", table)
    print(table)
    print(f"wrote {out / MANIFEST}, export.md, the solver in {out / 'solver'}, the C example in "
          f"{usage}")
    return body
