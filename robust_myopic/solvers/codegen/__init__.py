"""Generated C solvers: a conic formulation's compiled problem as library-free C.

:mod:`.generate` turns the compiled cvxpy problem of an SOCP formulation into a
custom C solver with cvxpygen and its QOCO backend (qocogen) and builds its Python
wrapper; :mod:`.backend` loads an export and solves the formulation's problem with
it (``solver="CODEGEN"``); :mod:`.harness` writes and runs the small C programs of
an export (usage example, timing harness). Needs the ``[codegen]`` extra
(cvxpygen, qocogen) and a C compiler; nothing here is imported by the package
unless it is used. Derivation and interface: ``formulations/codegen.md``.
"""

from __future__ import annotations

from .backend import (
    EXPORTABLE,
    MANIFEST,
    NOT_EXPORTABLE,
    GeneratedSolver,
    check_exportable,
    codegen_unavailable,
)

__all__ = ["EXPORTABLE", "MANIFEST", "NOT_EXPORTABLE", "GeneratedSolver", "check_exportable",
           "codegen_unavailable"]
