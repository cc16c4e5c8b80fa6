"""The C programs of an export: a usage example and a timing harness.

Both are written from the manifest (parameter names and sizes) and linked with the
generated C library ``libcpg.a`` that the wrapper's build leaves in
``solver/build/c/out`` (the same object code the Python wrapper runs):

- ``usage/example.c`` fills every parameter with the values of the exported
  problem instance (``cpg_update_<name>``), calls ``cpg_solve()`` and prints the
  status, iterations, solve time and the decision ``u``;
- ``usage/harness.c`` reads parameter vectors (one per cycle, the manifest's order,
  each parameter flattened column-major, float64) from a file, solves each
  ``repeats`` times and prints, per cycle, the median update and solve times, the
  status, iterations and ``u`` — the C-alone time of ``robust-myopic bench``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..._validate import FloatArray
from ...errors import SolverError
from .backend import DEFAULT_SETTINGS

__all__ = ["build_programs", "memory_sizes", "parameter_vector", "run_example",
           "run_harness", "write_programs"]

_UPDATE = """static void update_all(const double* v) {{
{body}
}}
"""

_NOW = """static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
"""

_EXAMPLE = """/* robust-myopic export: fill the parameters, solve, read the decision. */
#include <stdio.h>
#include <time.h>
#include "cpg_workspace.h"
#include "cpg_solve.h"

/* The exported problem instance, every parameter flattened column-major, in the order
   of export.json "parameters". */
static const double values[{total}] = {{
{values}
}};

{now}
{update}
int main(void) {{
  cpg_set_solver_default_settings();  /* QOCO's settings: once, before the first solve */
{settings}
  update_all(values);                 /* cpg_update_<name>(index, value) for each entry */
  double t0 = now();
  cpg_solve();                        /* canonicalise, QOCO solve, retrieve */
  double t1 = now();
  printf("status %d iterations %d solve_time_s %.9e\\n", (int)CPG_Result.info->status,
         (int)CPG_Result.info->iter, t1 - t0);
  for (int i = 0; i < {m}; i++) printf("u[%d] %.17g\\n", i, CPG_Result.prim->u[i]);
  return CPG_Result.info->status == 1 ? 0 : 1;
}}
"""

_HARNESS = """/* robust-myopic export: per-cycle C timing harness. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "cpg_workspace.h"
#include "cpg_solve.h"

{now}
{update}
static int cmp(const void* a, const void* b) {{
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}}

int main(int argc, char** argv) {{
  if (argc != 4) {{ fprintf(stderr, "usage: harness PARAMS.bin CYCLES REPEATS\\n"); return 2; }}
  FILE* f = fopen(argv[1], "rb");
  if (!f) {{ perror(argv[1]); return 2; }}
  int cycles = atoi(argv[2]), repeats = atoi(argv[3]);
  cpg_set_solver_default_settings();
{settings}
  static double v[{total}];
  double* ts = malloc(sizeof(double) * (size_t)repeats);
  double* tu = malloc(sizeof(double) * (size_t)repeats);
  for (int c = 0; c < cycles; c++) {{
    if (fread(v, sizeof(double), {total}, f) != {total}) {{
      fprintf(stderr, "short file\\n");
      return 2;
    }}
    for (int r = 0; r < repeats; r++) {{
      double t0 = now();
      update_all(v);
      double t1 = now();
      cpg_solve();
      double t2 = now();
      tu[r] = t1 - t0;
      ts[r] = t2 - t1;
    }}
    qsort(ts, (size_t)repeats, sizeof(double), cmp);
    qsort(tu, (size_t)repeats, sizeof(double), cmp);
    printf("%d %d %d %.9e %.9e", c, (int)CPG_Result.info->status, (int)CPG_Result.info->iter,
           tu[repeats / 2], ts[repeats / 2]);
    for (int i = 0; i < {m}; i++) printf(" %.17g", CPG_Result.prim->u[i]);
    printf("\\n");
  }}
  fclose(f);
  free(ts);
  free(tu);
  return 0;
}}
"""


def _update_body(parameters: Sequence[dict[str, Any]]) -> str:
    lines = []
    offset = 0
    for p in parameters:
        name, size = p["name"], int(p["size"])
        if size == 1:
            lines.append(f"  cpg_update_{name}(v[{offset}]);")
        else:
            lines.append(f"  for (int i = 0; i < {size}; i++) "
                         f"cpg_update_{name}(i, v[{offset} + i]);")
        offset += size
    return "\n".join(lines)


def parameter_vector(problem: Any, parameters: Sequence[dict[str, Any]]) -> FloatArray:
    """The values of ``problem``'s parameters in the manifest's order (column-major)."""
    by_name = {p.name(): p for p in problem.parameters()}
    parts = [np.asarray(by_name[p["name"]].value, dtype=float).reshape(-1, order="F")
             for p in parameters]
    return np.concatenate(parts) if parts else np.zeros(0)


def write_programs(directory: Path, parameters: Sequence[dict[str, Any]], m: int,
                   values: FloatArray, settings: dict[str, Any] | None = None) -> Path:
    """Write ``usage/example.c`` (with ``values``) and ``usage/harness.c``; the folder.

    ``settings``: QOCO settings both programs apply (default the backend's
    :data:`~robust_myopic.solvers.codegen.backend.DEFAULT_SETTINGS`).
    """
    chosen = DEFAULT_SETTINGS if settings is None else settings
    lines = "\n".join(f"  cpg_set_solver_{k}({v!r});" for k, v in chosen.items())
    usage = directory / "usage"
    usage.mkdir(parents=True, exist_ok=True)
    update = _UPDATE.format(body=_update_body(parameters))
    total = int(sum(int(p["size"]) for p in parameters))
    body = ",\n".join("  " + ", ".join(f"{x:.17g}" for x in values[i : i + 4])
                      for i in range(0, values.size, 4))
    (usage / "example.c").write_text(_EXAMPLE.format(total=total, values=body, now=_NOW,
                                                     update=update, m=m, settings=lines))
    (usage / "harness.c").write_text(_HARNESS.format(total=total, now=_NOW, update=update,
                                                     m=m, settings=lines))
    (usage / "Makefile").write_text(_makefile())
    return usage


def _makefile() -> str:
    return (
        "# Build the usage example and the timing harness against the generated C library\n"
        "# (libcpg.a, built with the Python wrapper by robust-myopic export).\n"
        "CC ?= cc\n"
        "INC = -I../solver/c/include -I../solver/c/solver_code\n"
        "LIB = ../solver/build/c/out/libcpg.a\n"
        "all: example harness\n"
        "example: example.c $(LIB)\n"
        "\t$(CC) -O2 $(INC) -o $@ example.c $(LIB) -lm\n"
        "harness: harness.c $(LIB)\n"
        "\t$(CC) -O2 $(INC) -o $@ harness.c $(LIB) -lm\n"
    )


def build_programs(usage: Path) -> float:
    """Compile ``usage/example`` and ``usage/harness``; seconds.

    Raises
    ------
    SolverError
        ``make`` or the compiler failed, or is missing.
    """
    import time

    if shutil.which("make") is None:
        raise SolverError("make is not on PATH (needed to build the usage example)")
    start = time.perf_counter()
    done = subprocess.run(["make", "-s", "all"], cwd=usage, capture_output=True, text=True,
                          check=False, env={**os.environ})
    if done.returncode != 0:
        tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-15:])
        raise SolverError(f"building the C programs in {usage} failed:\n{tail}")
    return time.perf_counter() - start


def run_example(usage: Path) -> dict[str, Any]:
    """Run ``usage/example``: ``{"status", "iterations", "solve_time_s", "u"}``."""
    done = subprocess.run([str(usage / "example")], capture_output=True, text=True,
                          check=False)
    out: dict[str, Any] = {"u": []}
    for line in done.stdout.splitlines():
        words = line.split()
        if words and words[0] == "status":
            out.update(status=int(words[1]), iterations=int(words[3]),
                       solve_time_s=float(words[5]))
        elif words and words[0].startswith("u["):
            out["u"].append(float(words[1]))
    if "status" not in out:
        raise SolverError(f"the usage example printed no status: {done.stdout!r} "
                          f"{done.stderr!r}")
    return out


def run_harness(usage: Path, vectors: FloatArray, repeats: int = 21) -> list[dict[str, Any]]:
    """Time the generated C alone on each row of ``vectors`` (one parameter vector per cycle).

    Returns per cycle ``{"status", "iterations", "update_s", "solve_s", "u"}`` (the median
    of ``repeats`` solves; status 1 = solved).
    """
    vectors = np.ascontiguousarray(vectors, dtype=np.float64)
    path = usage / "cycles.bin"
    vectors.tofile(path)
    try:
        done = subprocess.run([str(usage / "harness"), str(path), str(vectors.shape[0]),
                               str(int(repeats))], capture_output=True, text=True,
                              check=False)
    finally:
        path.unlink(missing_ok=True)
    if done.returncode != 0:
        raise SolverError(f"the timing harness failed: {done.stderr.strip()}")
    rows = []
    for line in done.stdout.splitlines():
        w = line.split()
        rows.append({"status": int(w[1]), "iterations": int(w[2]), "update_s": float(w[3]),
                     "solve_s": float(w[4]), "u": [float(x) for x in w[5:]]})
    return rows


def memory_sizes(binary: Path) -> dict[str, int] | None:
    """Static memory of a linked program from binutils ``size`` (Berkeley format): ``text``
    (code and constants), ``data`` (initialised) and ``bss`` (zeroed) bytes; None without
    ``size``. The generated solver allocates nothing at run time, so this is all of it."""
    if shutil.which("size") is None:
        return None
    done = subprocess.run(["size", str(binary)], capture_output=True, text=True, check=False)
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or len(lines) < 2:
        return None
    text, data, bss = (int(w) for w in lines[1].split()[:3])
    return {"text_bytes": text, "data_bytes": data, "bss_bytes": bss}
