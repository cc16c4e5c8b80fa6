"""Formulation-timing benchmarks: per-cycle latency, the Clarabel floor, the exact solver, growth.

Definitions (all times from :func:`time.perf_counter`, warm-up excluded):

* ``compile_s`` — building the cvxpy problem and its first canonicalisation;
* ``wall`` — one per-cycle re-solve of a conic formulation: writing this cycle's
  parameters (the numpy folding and the separating half-spaces at the
  reference input) plus the solve on the cached parametric program and
  reading the solution back; for ``sampling``, one decision;
* ``update`` / ``resolve`` — the two parts of ``wall``;
* ``solver`` — Clarabel's own solve time as it reports it;
* ``floor`` — ``clarabel.DefaultSolver`` setup + solve, called directly on the
  same canonical data cvxpy produced (data preparation not timed);
  ``overhead_ratio = wall / floor``;
* ``decision`` — a whole decision as the controller runs it (every start and
  pass of the linearisation); ``decision_floor_ratio = decision / floor`` (the
  headline: how many Clarabel setups + solves one decision costs);
* ``solves_mean`` — the programs one decision solves, on average (every start and pass, and
  the fallback programs of a decision without a certified optimum);
* ``speedup_vs_sampling`` — the sampling solver's time at the coarsest grid
  whose decision is within 1 % of its own exact optimum (``matched quality``),
  divided by the formulation's median decision time.

The truth simulator's cost (:func:`time_truth`): ``PolyhedronGravity`` per
field point, one point per call (``gravity_single_s_per_point``, as the lander's
integrator calls it) and all points in one call (``gravity_batched_s_per_point``),
on points 1–300 m above the surface, with ESA's polyhedral-gravity on the same
points (``parallel=False``) when the caller supplies it (the package does not import
that GPL code; the tests do); and
``ShapeModel.first_intersection`` per call on predicted descent paths of the landing
term's polyline (:data:`~robust_myopic.goodness.landing.TOUCHDOWN_SAMPLES` samples)
(``first_intersection_s_per_call``, as the landing term calls it).
"""

from __future__ import annotations

import platform
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import clarabel
import numpy as np

from ..goodness.landing import TOUCHDOWN_SAMPLES
from ..problem import Problem
from ..sim.plant.gravity import BENNU_GM, PolyhedronGravity
from ..sim.plant.shape import ShapeModel
from ..solvers import make_formulation
from ..solvers.conic.base import ConicFormulation
from ..solvers.conic.direct import DirectCache
from ..solvers.exact.sampling import SamplingSolver

__all__ = [
    "FormulationTiming",
    "GravityReference",
    "machine_info",
    "matched_sampling_time",
    "peak_memory",
    "scaling_fit",
    "time_conic",
    "time_sampling",
    "time_truth",
]


@dataclass
class FormulationTiming:
    """Raw timings of one formulation on one instance family."""

    compile_s: float = 0.0
    wall: list[float] = field(default_factory=list)
    update: list[float] = field(default_factory=list)
    resolve: list[float] = field(default_factory=list)
    solver: list[float] = field(default_factory=list)
    floor: list[float] = field(default_factory=list)
    decision: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    #: Per decision, the working-set size and the solves of the cut loops (``cutting-set``).
    cuts: list[int] = field(default_factory=list)
    cut_iterations: list[int] = field(default_factory=list)
    #: Per decision, the programs it solved (conic formulations: the difference of the
    #: formulation's ``solves`` counter across it; fallback programs included).
    solves: list[int] = field(default_factory=list)

    def summary(self) -> dict[str, float | None]:
        """Medians, p95 and max (seconds)."""

        def q(values: Sequence[float], p: float) -> float | None:
            return float(np.percentile(values, p)) if len(values) else None

        wall_med = q(self.wall, 50)
        floor_med = q(self.floor, 50)
        return {
            "compile_s": self.compile_s,
            "wall_median_s": wall_med,
            "wall_p95_s": q(self.wall, 95),
            "wall_max_s": max(self.wall) if self.wall else None,
            "update_median_s": q(self.update, 50),
            "resolve_median_s": q(self.resolve, 50),
            "solver_median_s": q(self.solver, 50),
            "floor_median_s": floor_med,
            "overhead_ratio": _ratio(wall_med, floor_med),
            "resolve_overhead_ratio": _ratio(q(self.resolve, 50), floor_med),
            "decision_median_s": q(self.decision, 50),
            "decision_p95_s": q(self.decision, 95),
            "decision_floor_ratio": _ratio(q(self.decision, 50), floor_med),
            "iterations_median": q(self.iterations, 50),
            "samples": len(self.wall),
            "cuts_median": q(self.cuts, 50),
            "cuts_max": max(self.cuts) if self.cuts else None,
            "cut_iterations_median": q(self.cut_iterations, 50),
            "cut_iterations_max": max(self.cut_iterations) if self.cut_iterations else None,
            "solves_mean": float(np.mean(self.solves)) if self.solves else None,
        }


def _ratio(num: float | None, den: float | None) -> float | None:
    return num / den if num and den else None


def time_conic(
    name: str, problems: Sequence[Problem], repeats: int = 3, solver: str | None = None,
) -> FormulationTiming:
    """Time a conic formulation on ``problems`` (the first solve is the warm-up)."""
    formulation = make_formulation(name, None, solver)
    assert isinstance(formulation, ConicFormulation)
    timing = FormulationTiming()
    start = time.perf_counter()
    formulation.compile(problems[0])
    timing.compile_s = time.perf_counter() - start
    formulation.solve(problems[0])  # warm-up
    for problem in problems:
        for _ in range(repeats):
            formulation.forget_reuse()  # a whole decision, not a repeat of the last one
            solves = formulation.solves
            t0 = time.perf_counter()
            decision = formulation.solve(problem)
            timing.decision.append(time.perf_counter() - t0)
            timing.solves.append(formulation.solves - solves)
            if "cuts" in decision.details:
                timing.cuts.append(int(decision.details["cuts"]))
                timing.cut_iterations.append(int(decision.details["cut_iterations"]))
            t0 = time.perf_counter()
            formulation.linearise(problem, problem.decision_set.clip(problem.reference_u))
            comp = formulation.compiled
            assert comp is not None
            t1 = time.perf_counter()
            _, solver_time, iters = formulation.run(comp.program)
            t2 = time.perf_counter()
            timing.update.append(t1 - t0)
            timing.resolve.append(t2 - t1)
            timing.wall.append(t2 - t0)
            timing.solver.append(solver_time)
            timing.iterations.append(iters)
            timing.floor.append(clarabel_floor(comp.problem))
    return timing


def clarabel_floor(prob: Any) -> float:
    """Clarabel setup + solve on the problem's current canonical data (preparation untimed)."""
    data, _, _ = prob.get_problem_data("CLARABEL", enforce_dpp=True)
    cache = DirectCache.of(prob, data)
    if cache is None:
        return float("nan")
    P, q, A, b = cache.canonical(data)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    t0 = time.perf_counter()
    clarabel.DefaultSolver(P, q, A, b, cache.cones, settings).solve()
    return time.perf_counter() - t0


def time_sampling(
    problems: Sequence[Problem], options: dict[str, Any] | None = None, repeats: int = 1,
) -> FormulationTiming:
    """Time the sampling solver (one decision per sample)."""
    solver = SamplingSolver(options)
    timing = FormulationTiming()
    solver.solve(problems[0])  # warm-up
    for problem in problems:
        for _ in range(repeats):
            t0 = time.perf_counter()
            d = solver.solve(problem)
            elapsed = time.perf_counter() - t0
            timing.wall.append(elapsed)
            timing.decision.append(elapsed)
            timing.iterations.append(d.iterations)
    return timing


#: Grid budgets tried, coarse to fine, for the matched-quality sampling time.
MATCH_BUDGETS = (4, 9, 16, 36, 64, 144, 256, 576, 1024, 2500, 6400)


def matched_sampling_time(problem: Problem, tolerance: float = 0.01) -> dict[str, Any]:
    """Sampling time at the coarsest grid (no refinement) matching the exact optimum within 1 %.

    The exact optimum is the default sampling solver's value; a grid budget
    matches when the exact worst case at its decision is within ``tolerance``
    (relative) of it. If no pure grid matches, the default solver (grid,
    pattern search and polish) is the matched configuration.
    """
    reference = SamplingSolver({"time_limit": None})
    t0 = time.perf_counter()
    best = reference.solve(problem)
    default_time = time.perf_counter() - t0
    if not np.isfinite(best.value):
        return {"matched": False, "time_s": default_time, "budget": None}
    for budget in MATCH_BUDGETS:
        grid = SamplingSolver({"grid_budget": budget, "refine_levels": 0, "polish": False})
        t0 = time.perf_counter()
        d = grid.solve(problem)
        elapsed = time.perf_counter() - t0
        value, _, _ = reference.evaluate(problem, d.u)
        if np.isfinite(value) and value >= best.value - tolerance * max(abs(best.value), 1e-12):
            return {"matched": True, "time_s": elapsed, "budget": budget}
    return {"matched": True, "time_s": default_time, "budget": "default"}


def peak_memory(run: Callable[[], Any]) -> int:
    """Peak traced allocation (bytes) of ``run()`` — a separate, untimed run."""
    tracemalloc.start()
    try:
        run()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return int(peak)


def scaling_fit(sizes: Sequence[float], times: Sequence[float]) -> dict[str, float | None]:
    """Fits of latency against size: power law exponent and exponential rate (least squares)."""
    x = np.asarray(sizes, dtype=float)
    y = np.asarray(times, dtype=float)
    ok = (x > 0) & (y > 0) & np.isfinite(y)
    if ok.sum() < 2:
        return {"exponent": None, "exp_rate": None}
    exponent = float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])
    rate = float(np.polyfit(x[ok], np.log(y[ok]), 1)[0])
    return {"exponent": exponent, "exp_rate": rate}


def machine_info() -> dict[str, Any]:
    """The machine and library versions a benchmark ran on."""
    import os

    import cvxpy
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "cvxpy": cvxpy.__version__,
        "clarabel": getattr(clarabel, "__version__", "unknown"),
    }


def _median_time(run: Callable[[], Any], repeats: int) -> float:
    """Median wall time of ``run()`` over ``repeats`` calls after one warm-up call."""
    run()
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


#: A reference gravity evaluator for the comparison row: called as
#: ``reference(shape, density, points)``, it returns a function evaluating the field at all
#: ``points`` serially (one thread), to be timed.
GravityReference = Callable[[ShapeModel, float, Any], Callable[[], Any]]


def time_truth(shape: ShapeModel, points: int = 200, paths: int = 20, repeats: int = 3,
               seed: int = 0, reference: GravityReference | None = None) -> dict[str, Any]:
    """The truth simulator's cost on ``shape``: gravity per point and a path's surface crossing.

    Parameters
    ----------
    shape : ShapeModel
        The body (metres).
    points : int
        Field points, 1–300 m above random faces.
    paths : int
        Descent paths of ``TOUCHDOWN_SAMPLES - 1`` segments, the landing term's polyline
        (300 s of constant-acceleration flight from 10–300 m above random faces).
    repeats : int
        Timed repetitions (median; one warm-up run first).
    seed : int
        Seed of the points and paths.
    reference : callable, optional
        Another gravity implementation timed on the same points in the same run
        (``esa_gravity_s_per_point``; None without one). The package never
        imports one itself: ESA's polyhedral-gravity, the usual reference, is
        GPL and a test-time cross-check only (``tests/test_bench_truth.py``
        passes it when it is installed).
    """
    rng = np.random.default_rng(seed)
    gravity = PolyhedronGravity(shape, GM=BENNU_GM)
    faces = rng.integers(0, shape.faces.shape[0], size=points)
    normals = shape.face_normals
    X = (shape.triangles[faces].mean(axis=1)
         + rng.uniform(1.0, 300.0, size=(points, 1)) * normals[faces])
    single = _median_time(lambda: [gravity.evaluate(x[None]) for x in X], repeats) / points
    batched = _median_time(lambda: gravity.evaluate(X), repeats) / points
    s = np.linspace(0.0, 300.0, TOUCHDOWN_SAMPLES)[:, None]
    starts = rng.integers(0, shape.faces.shape[0], size=paths)
    polylines = [shape.triangles[f].mean(axis=0) + rng.uniform(10.0, 300.0) * normals[f]
                 + (rng.normal(size=3) * 0.3 - 0.5 * normals[f]) * s
                 + rng.normal(size=3) * 1e-3 * s * s for f in starts]
    hits = sum(shape.first_intersection(p[:-1], p[1:])[0] is not None for p in polylines)
    crossing = _median_time(
        lambda: [shape.first_intersection(p[:-1], p[1:]) for p in polylines], repeats) / paths
    return {
        "body": shape.name, "faces": int(shape.faces.shape[0]),
        "edges": int(shape.edges.shape[0]), "points": points,
        "gravity_single_s_per_point": single, "gravity_batched_s_per_point": batched,
        "esa_gravity_s_per_point": (
            None if reference is None
            else _median_time(reference(shape, gravity.density, X), repeats) / points),
        "first_intersection_s_per_call": crossing,
        "first_intersection_segments": TOUCHDOWN_SAMPLES - 1,
        "first_intersection_paths": paths, "first_intersection_hits": hits,
    }
