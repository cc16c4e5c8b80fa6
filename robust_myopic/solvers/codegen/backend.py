"""The generated solver of an export as the numerical backend of its formulation.

An export directory holds ``export.json`` (the manifest: formulation, parameters
and variables with their shapes, slots, cone sizes, the wrapper module's name) and
``solver/`` (cvxpygen's code and the built Python wrapper). :class:`GeneratedSolver`
loads the wrapper, checks that a compiled problem has exactly the exported
parameters and variables, and solves it: every parameter value is handed to the C
code (``cpg_update_*`` then ``cpg_solve``), the primal values are written back into
the cvxpy variables, so the formulation certifies the decision in numpy exactly as
after a Clarabel solve.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path
from typing import Any

import cvxpy as cp
import numpy as np

from ...errors import CodegenError, InvalidParameterError, UnknownFormulationError
from ..conic.direct import SOLVED

__all__ = ["DEFAULT_SETTINGS", "EXPORTABLE", "MANIFEST", "NOT_EXPORTABLE", "QOCO_STATUS",
           "GeneratedSolver", "check_exportable", "codegen_unavailable", "leaf_table",
           "load_backend"]

#: Formulations whose compiled problem can be exported (linear and second-order cones only).
EXPORTABLE = ("box-socp", "ellipsoid-socp", "cutting-set")

#: Formulations that cannot be exported, and why.
NOT_EXPORTABLE = {
    "ellipsoid-sdp": (
        "its target bound is a linear matrix inequality (a positive-semidefinite cone, "
        "S-lemma); QOCO, the library-free generated solver, handles only linear and "
        "second-order cones. Export box-socp or ellipsoid-socp (same rows, SOC target bound)"),
    "sampling": (
        "it is the exact reference solver (grid, branch and bound and exact safety "
        "tests), not one conic program; export a conic SOCP formulation"),
}

#: QOCO settings the backend applies over qocogen's defaults:
#:
#: - ``bisect_iters = 10`` bisection steps of the second-order-cone line search instead of 5
#:   (with 5, QOCO stops with a numerical error on a cycle of the robust Example 1 run that
#:   Clarabel solves);
#: - ``abstol = reltol = 1e-9`` instead of 1e-7. A solution must meet the robust half-space
#:   rows (shifted by ``SAFETY_TOL`` = 1e-6 m) to within the certificate's margin
#:   ``SAFETY_TOL / 2`` = 5e-7 m, else the decision falls back. QOCO's stopping test bounds
#:   its scaled primal residual by ``abstol + reltol * max(|Gx|, |h|, ...)``, not a row's
#:   violation in metres: at 1e-7 the landing's solutions violated a row by up to 9.7e-7 m
#:   (all 59 cycles of the adversarial landing), so whether a cycle fell back depended on
#:   the floating-point path (the host BLAS's kernels, the build's vector instructions); at
#:   1e-8 by up to 2.5e-7 m, at 1e-9 by up to 8e-8 m (six times inside the margin) for 8 %
#:   more iterations (``formulations/codegen.md``);
#: - ``iter_ref_iters = 5`` refinement steps of each KKT solve instead of 1. With 1, QOCO
#:   stagnates at ``optimal_inaccurate`` on a landing cycle Clarabel solves (``u`` 1.2e-5
#:   away). With 3 it did so on cycle 44 of the adversarial landing on a 2026-12-21 machine
#:   (every solve ``optimal_inaccurate``, a row violated by 1.3e-5 m, so the decision fell
#:   back), where the same code had passed before. 5 solves it, and so do 10 and
#:   ``bisect_iters = 20``. More iterations or tolerances of 1e-8 do not.
DEFAULT_SETTINGS: dict[str, Any] = {"bisect_iters": 10, "abstol": 1e-9, "reltol": 1e-9,
                                   "iter_ref_iters": 5}

#: Name of the manifest written into an export directory.
MANIFEST = "export.json"

#: QOCO exit codes (``qoco_custom`` ``QOCO_CUSTOM_*``) -> cvxpy status. QOCO has no
#: infeasibility certificate: an infeasible problem ends at the iteration cap or with a
#: numerical error (the formulation then proves infeasibility from its fallback program).
QOCO_STATUS = {0: cp.SOLVER_ERROR, 1: cp.OPTIMAL, 2: cp.OPTIMAL_INACCURATE,
               3: cp.SOLVER_ERROR, 4: cp.USER_LIMIT}


def check_exportable(formulation: str) -> str:
    """Return ``formulation`` if it can be exported, else raise with the reason.

    Raises
    ------
    CodegenError
        ``ellipsoid-sdp`` or ``sampling`` (the message says why).
    UnknownFormulationError
        Any other name not in :data:`EXPORTABLE`.
    """
    if formulation in EXPORTABLE:
        return formulation
    if formulation in NOT_EXPORTABLE:
        raise CodegenError(
            f"formulation {formulation!r} cannot be exported: {NOT_EXPORTABLE[formulation]}")
    raise UnknownFormulationError(
        f"unknown formulation {formulation!r} for export; valid names are {list(EXPORTABLE)}")


def codegen_unavailable() -> str | None:
    """Why code generation cannot run here (None when it can).

    Checks the ``[codegen]`` extra (cvxpygen, qocogen), a C compiler and cmake.
    """
    for module in ("cvxpygen", "qocogen"):
        if importlib.util.find_spec(module) is None:
            return (f"{module} is not installed (install the extra: "
                    "python -m pip install -e '.[codegen]')")
    if not any(shutil.which(cc) for cc in ("cc", "gcc", "clang")):
        return "no C compiler (cc, gcc or clang) on PATH"
    if shutil.which("cmake") is None:
        return "cmake is not on PATH"
    return None


def leaf_table(leaves: list[Any]) -> list[dict[str, Any]]:
    """``[{"name", "shape", "size"}]`` of cvxpy parameters or variables, in order."""
    return [{"name": leaf.name(), "shape": [int(d) for d in leaf.shape],
             "size": int(leaf.size)} for leaf in leaves]


def _load_module(path: Path, name: str) -> Any:
    """Import the built wrapper ``name`` from the export's solver folder."""
    found = sorted(path.glob(f"{name}*.so")) + sorted(path.glob(f"{name}*.pyd"))
    if not found:
        raise CodegenError(
            f"codegen_dir {path.parent} has no built wrapper {name} in {path}; run "
            "robust-myopic export again (it builds the wrapper)")
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, found[0])
    if spec is None or spec.loader is None:  # pragma: no cover - a file we just found
        raise CodegenError(f"cannot import the generated wrapper {found[0]}")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except ImportError as exc:  # built for another Python or machine
        raise CodegenError(
            f"codegen_dir {path.parent}: the generated wrapper {found[0].name} does not import "
            f"here ({exc}); run robust-myopic export again on this machine") from exc
    sys.modules[name] = module
    return module


class GeneratedSolver:
    """The generated C solver of one export.

    Parameters
    ----------
    directory : str or path
        An export directory written by ``robust-myopic export``
        (:func:`robust_myopic.jobs.export_job`).

    Raises
    ------
    CodegenError
        The directory, its manifest or its built wrapper is missing or unreadable
        (the message names ``codegen_dir`` and says to export again).

    Notes
    -----
    The generated C code keeps its workspace in global arrays, so every solver of one
    export in a process shares it: solves run one after the other (each writes every
    parameter first), not from several threads at once.
    """

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        manifest = self.directory / MANIFEST
        if not manifest.is_file():
            raise CodegenError(
                f"codegen_dir {str(directory)!r} has no {MANIFEST}; create it with "
                "robust-myopic export --scenario ... --formulation ... --out DIR")
        try:
            self.manifest: dict[str, Any] = json.loads(manifest.read_text())
            self.formulation = str(self.manifest["formulation"])
            self.pair_slots = int(self.manifest["pair_slots"])
            self.parameters = list(self.manifest["parameters"])
            self.variables = list(self.manifest["variables"])
            module = str(self.manifest["module"])
        except (ValueError, KeyError, TypeError) as exc:
            raise CodegenError(
                f"codegen_dir {str(directory)!r}: {MANIFEST} is not an export manifest "
                f"({type(exc).__name__}: {exc}); export again") from exc
        self.module = _load_module(self.directory / "solver", module)
        self.settings: dict[str, Any] = dict(DEFAULT_SETTINGS)
        #: Solves run by this object.
        self.solves = 0

    def check(self, problem: cp.Problem, formulation: str, pair_slots: int) -> None:
        """Raise unless ``problem`` has exactly the exported parameters and variables.

        Raises
        ------
        CodegenError
            Another formulation, slot count, parameter or variable set (the message
            names the first difference and says to export for this controller).
        """
        fix = ("export the solver of this controller (same scenario, formulation, "
               "controller and delta) and pass that directory as codegen_dir")
        if formulation != self.formulation:
            raise CodegenError(
                f"codegen_dir {str(self.directory)!r} holds a {self.formulation} solver, "
                f"not {formulation}; {fix}")
        if pair_slots != self.pair_slots:
            raise CodegenError(
                f"codegen_dir {str(self.directory)!r}: the problem holds {pair_slots} "
                f"robust half-space slots, the export {self.pair_slots}; {fix}")
        for kind, mine, theirs in (("parameters", leaf_table(problem.parameters()),
                                    self.parameters),
                                   ("variables", leaf_table(problem.variables()),
                                    self.variables)):
            a = sorted((d["name"], tuple(d["shape"])) for d in mine)
            b = sorted((d["name"], tuple(d["shape"])) for d in theirs)
            if a != b:
                diff = sorted(set(a) ^ set(b))[:3]
                raise CodegenError(
                    f"codegen_dir {str(self.directory)!r}: the problem's {kind} differ from "
                    f"the export's (first differences {diff}); {fix}")

    def slots_for(self, total: int, need: int | None) -> int | None:
        """The export's slots for a structure of ``total`` rows (None without rows).

        Raises
        ------
        CodegenError
            ``need`` rows may be active, more than the export holds.
        """
        if not total:
            return None
        if need is not None and need > self.pair_slots:
            raise CodegenError(
                f"{need} robust half-space rows may be active but the export in codegen_dir "
                f"holds {self.pair_slots} slots; export again with --slots {total} (the "
                "default: every row)")
        return self.pair_slots

    def configure(self, options: dict[str, Any]) -> None:
        """Solver settings of the generated QOCO (``max_iters``, ``abstol``, ...), over
        :data:`DEFAULT_SETTINGS`.

        Raises
        ------
        CodegenError
            A setting the generated solver does not have (the message lists them).
        """
        valid = sorted(k[len("set_solver_"):] for k in dir(self.module)
                       if k.startswith("set_solver_") and k != "set_solver_default_settings")
        for key in options:
            if key not in valid:
                raise CodegenError(
                    f"solver_options key {key!r} is not a setting of the generated QOCO "
                    f"solver; valid keys are {valid}")
        self.settings = {**DEFAULT_SETTINGS, **options}

    def solve(self, problem: cp.Problem) -> tuple[str, float, int]:
        """Solve ``problem`` (checked with :meth:`check`) with the generated code.

        Returns ``(cvxpy status, C solve time in s, iterations)``; on success the
        primal values are written into the problem's variables, otherwise cleared.
        """
        mod = self.module
        mod.set_solver_default_settings()
        for key, value in self.settings.items():
            getattr(mod, f"set_solver_{key}")(value)
        upd = mod.cpg_updated()
        par = mod.cpg_params()
        for param in problem.parameters():
            name = param.name()
            value = param.value
            if value is None:
                raise CodegenError(f"parameter {name} has no value; assign it before solving")
            setattr(upd, name, True)
            arr = np.asarray(value, dtype=float)
            # cvxpygen holds a one-entry parameter as a double, any other as an array
            setattr(par, name, float(arr.reshape(-1)[0]) if param.size == 1
                    else arr.reshape(-1, order="F").tolist())
        result = mod.solve(upd, par)
        info = result.cpg_info
        status = QOCO_STATUS.get(int(info.status), cp.SOLVER_ERROR)
        prim = result.cpg_prim
        self.solves += 1
        for var in problem.variables():
            if status in SOLVED:
                value = np.asarray(getattr(prim, var.name()), dtype=float)
                var.value = (float(value.reshape(-1)[0]) if not var.shape
                             else value.reshape(var.shape, order="F"))
            else:
                var.value = None
        return status, float(info.time), int(info.iter)


def load_backend(formulation: str, solver: str, directory: Any,
                 options: dict[str, Any]) -> GeneratedSolver | None:
    """The generated solver of a formulation built with ``solver`` (None unless "CODEGEN").

    Raises
    ------
    InvalidParameterError
        ``codegen_dir`` without ``solver="CODEGEN"``, or "CODEGEN" without it.
    CodegenError
        The formulation cannot be exported, or the export is unusable.
    """
    if solver != "CODEGEN":
        if directory is not None:
            raise InvalidParameterError(
                f"codegen_dir is used only with solver='CODEGEN' (got solver {solver!r}); pass "
                "solver='CODEGEN' or drop codegen_dir")
        return None
    check_exportable(formulation)
    if directory is None:
        raise InvalidParameterError(
            "solver='CODEGEN' needs the option codegen_dir (an export directory of "
            f"robust-myopic export --formulation {formulation} --out DIR)")
    generated = GeneratedSolver(directory)
    generated.configure(options)
    return generated
