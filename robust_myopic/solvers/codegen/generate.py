"""Generate, patch and build the C solver of a compiled conic problem.

cvxpygen (``generate_code(..., solver="QOCOGEN", wrapper=False)``) writes the C
code: the parameter-to-data map as static sparse arrays (``cpg_workspace.c``), the
update / canonicalise / retrieve functions (``cpg_solve.c``) and qocogen's custom
QOCO solver for this cone structure (``solver_code/``: static memory, no library).
Its Python wrapper is a pybind11 module named ``cpg_module`` whose classes are
registered globally, so two exports cannot be imported into one process; the
wrapper source is therefore renamed to a name unique to the export and its classes
made module-local before it is built (the C code is untouched).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cvxpy as cp
import numpy as np

from ...errors import CodegenError, InvalidParameterError, SolverError
from .backend import codegen_unavailable

__all__ = ["MARCH", "build_wrapper", "code_size", "generate_solver", "library_flags",
           "patch_wrapper"]


@contextlib.contextmanager
def _inside(directory: Path) -> Iterator[None]:
    """Work inside ``directory`` (cvxpygen writes its code folder relative to the cwd)."""
    before = os.getcwd()
    os.chdir(directory)
    try:
        yield
    finally:
        os.chdir(before)


_INTS = (int, np.integer)

#: Instruction sets an export's C library is built for (option ``march``):
#: ``"portable"`` (default), the compiler's default target (x86-64: SSE2, no FMA): the
#: library runs on every machine of the architecture and computes the same floating-point
#: results on each; ``"native"``, qocogen's own ``-march=native`` (which cvxpygen's build
#: drops): the build machine's vector instructions and fused multiply-adds, so the export
#: runs only where those exist and rounds differently on each kind of machine. Measured
#: (whole-process C timing harness, medians): native / portable 0.85 on Example 1 (AVX-512
#: build machine), 1.08 on the landing (AVX2 flags) — ``formulations/codegen.md``.
MARCH = ("portable", "native")


def library_flags(march: str = "portable") -> str:
    """CMake lines appended to the generated C library's ``CMakeLists.txt``: the
    instruction set (``march``, one of :data:`MARCH`) and qocogen's unrolled
    factorisation ``ldl.c`` at -O1.

    Raises
    ------
    InvalidParameterError
        ``march`` is not in :data:`MARCH`.
    """
    if march not in MARCH:
        raise InvalidParameterError(f"march must be one of {list(MARCH)}, got {march!r}")
    native = '\nset (CMAKE_C_FLAGS "${CMAKE_C_FLAGS} -march=native")' if march == "native" else ""
    return (native + "\nset_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/solver_code/"
            'ldl.c PROPERTIES COMPILE_OPTIONS "-O1")\n')


class _ScalarIndex:
    """Fast ``M[i, j]`` of CSC matrices while qocogen generates a solver.

    qocogen writes its custom solver by reading the KKT blocks element by element
    (``P[i, j]``, ``G[i, j]``, ``L[i, j]`` over every pair of indices); scipy's
    generic indexing costs ~15 µs a read, which makes a landing problem (a KKT system
    of ~3000 rows) take many minutes. Inside this context a read of an integer pair
    is a dictionary lookup built on the matrix's first read (the same value and type
    scipy returns); any other key goes to scipy. qocogen does not modify a matrix
    after reading it (it fixes explicit zeros first), and the generated files are
    identical with and without it (``tests/test_codegen.py``).
    """

    def __enter__(self) -> _ScalarIndex:
        import scipy.sparse as sp

        self.cls = sp.csc_matrix
        self.before = self.cls.__dict__.get("__getitem__")
        generic = self.cls.__getitem__
        tables: dict[int, tuple[Any, dict[tuple[int, int], Any]]] = {}

        def getitem(mat: Any, key: Any) -> Any:
            if (isinstance(key, tuple) and len(key) == 2 and isinstance(key[0], _INTS)
                    and isinstance(key[1], _INTS) and key[0] >= 0 and key[1] >= 0):
                key = (int(key[0]), int(key[1]))
                entry = tables.get(id(mat))
                if entry is None or entry[0] is not mat:
                    coo = mat.tocoo()
                    coo.sum_duplicates()
                    kind = mat.dtype.type
                    table = {(int(r), int(c)): kind(v) for r, c, v in
                             zip(coo.row.tolist(), coo.col.tolist(), coo.data.tolist(),
                                 strict=True)}
                    entry = (mat, table)
                    tables[id(mat)] = entry
                if key[0] < mat.shape[0] and key[1] < mat.shape[1]:
                    return entry[1].get(key, mat.dtype.type(0))
            return generic(mat, key)

        self.cls.__getitem__ = getitem
        return self

    def __exit__(self, *exc: object) -> None:
        if self.before is None:
            del self.cls.__getitem__
        else:  # pragma: no cover - scipy defines it on a base class today
            self.cls.__getitem__ = self.before


def patch_wrapper(solver_dir: Path, module: str, march: str = "portable") -> None:
    """Rename the pybind11 wrapper to ``module`` and make its classes module-local; build
    the C library for ``march`` (:func:`library_flags`)."""
    cpp = solver_dir / "cpp" / "src" / "cpg_module.cpp"
    text = cpp.read_text()
    if "PYBIND11_MODULE(cpg_module, m)" not in text:
        raise CodegenError(f"unexpected wrapper source {cpp} (cvxpygen's layout changed)")
    text = text.replace("PYBIND11_MODULE(cpg_module, m)", f"PYBIND11_MODULE({module}, m)")
    text = re.sub(r'py::class_<(\w+)>\(m, "(\w+)"\)',
                  r'py::class_<\1>(m, "\2", py::module_local())', text)
    cpp.write_text(text)
    cmake = solver_dir / "CMakeLists.txt"
    cmake.write_text(re.sub(r"\bcpg_module\b(?!\.cpp)", module, cmake.read_text()))
    # build the C library once: no second copy for cvxpygen's example program (the export
    # has its own), and keep the build folder, whose libcpg.a the usage programs link
    c_cmake = solver_dir / "c" / "CMakeLists.txt"
    text = re.sub(r"(?m)^add_executable \(cpg_example .*$", "", c_cmake.read_text())
    # qocogen's unrolled factorisation (ldl.c, megabytes for a landing problem) takes gcc
    # minutes at -O2/-O3 for a solve within 3 % of -O1's (measured on Example 1)
    c_cmake.write_text(text + library_flags(march))
    project = solver_dir / "pyproject.toml"
    text = project.read_text()
    if "[tool.scikit-build]" not in text:
        raise CodegenError(f"unexpected {project} (cvxpygen's layout changed)")
    project.write_text(text.replace("[tool.scikit-build]",
                                    '[tool.scikit-build]\nbuild-dir = "build"'))


def build_wrapper(solver_dir: Path) -> float:
    """Build the wrapper in place (CMake via scikit-build-core, as cvxpygen does); seconds.

    Raises
    ------
    SolverError
        The build failed (the message holds the compiler's last lines).
    """
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-deps",
         "--no-compile", "--quiet", "--target", ".", "."],
        cwd=solver_dir, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-15:])
        raise SolverError(f"building the generated wrapper in {solver_dir} failed:\n{tail}")
    return time.perf_counter() - start


def code_size(solver_dir: Path) -> dict[str, int]:
    """Bytes of generated C source and headers (``c/``), and of the solver part alone."""
    c_dir = solver_dir / "c"
    files = [p for p in c_dir.rglob("*") if p.suffix in (".c", ".h") and "build" not in p.parts
             and p.name != "runtest.c"]
    solver = [p for p in files if "solver_code" in p.parts]
    return {"c_bytes": sum(p.stat().st_size for p in files),
            "solver_code_bytes": sum(p.stat().st_size for p in solver),
            "files": len(files)}


def generate_solver(problem: cp.Problem, directory: Path, tag: str,
                    march: str = "portable") -> dict[str, Any]:
    """Generate and build the C solver of ``problem`` into ``directory/solver``.

    Parameters
    ----------
    problem : cvxpy.Problem
        A DPP problem with named parameters and variables (a compiled formulation's).
    directory : path
        The export directory (created if needed).
    tag : str
        Text the wrapper's unique module name is derived from.
    march : {"portable", "native"}, optional
        Instruction set of the C library (:data:`MARCH`).

    Returns
    -------
    dict
        ``module`` (wrapper name), ``generate_s``, ``build_s`` and :func:`code_size`.

    Raises
    ------
    CodegenError
        The extra or a compiler is missing (the message says what to install).
    InvalidParameterError
        ``march`` is not in :data:`MARCH`.
    SolverError
        cvxpygen or the build failed.
    """
    library_flags(march)  # checks march before any work
    missing = codegen_unavailable()
    if missing is not None:
        raise CodegenError(f"cannot export here: {missing}")
    from cvxpygen import cpg  # the [codegen] extra

    directory.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha1(f"{tag}:{directory.resolve()}:{time.time_ns()}".encode()).hexdigest()
    module = f"rm_cpg_{digest[:12]}"
    start = time.perf_counter()
    log = io.StringIO()
    try:
        with _inside(directory), contextlib.redirect_stdout(log), _ScalarIndex():
            cpg.generate_code(problem, code_dir="solver", solver="QOCOGEN", wrapper=False)
    except Exception as exc:
        raise SolverError(f"cvxpygen could not generate the solver: {type(exc).__name__}: "
                          f"{exc}") from exc
    generate_s = time.perf_counter() - start
    solver_dir = directory / "solver"
    patch_wrapper(solver_dir, module, march)
    build_s = build_wrapper(solver_dir)
    return {"module": module, "generate_s": generate_s, "build_s": build_s,
            **code_size(solver_dir)}
