"""Side by side: robust-myopic learning on the fly against do-mpc's robust multi-stage NMPC
given the true model (``robust-myopic compare``; the NMPC needs the ``[compare]`` extra).

**The advantage do-mpc has** (:data:`MODEL_ADVANTAGE`): the NMPC is given the plant's true
equations — the same ones the simulator integrates — while robust-myopic knows no dynamics
and learns a local control-affine model from its ``m + 1`` probes every cycle (plus the
scene's side information: Lipschitz constants, not a model).

**What is the same for both.** The scene (start, goal, obstacle and its margin, the input box
U), the true plant of :mod:`robust_myopic.sim.plant` that both are simulated on (exact
propagation, ``fine_steps`` recorded states per interval), the number of cycles and their
length ``T = (m + 1) ε``, the observation-error model, its bound ``e`` and its seed: both
loops observe at the same times (every ``ε``), so the ``j``-th observation has the same error
in both runs for the error models whose draws do not depend on the path (constant, uniform,
random walk). robust-myopic runs the scene's robust controller with ``Δ = e``
(:func:`~robust_myopic.studies.scenarios.example1.run_example1`,
:func:`~robust_myopic.studies.scenarios.unicycle.run_unicycle`); the NMPC's tree uses the same
``Δ = e``. The judges are the simulator's: ``collided`` and ``min_clearance`` by
:func:`~robust_myopic.sim.simulate.path_clearance` on the fine true path against the true
obstacle, ``final_distance`` of the last true position.

**The NMPC** (:mod:`robust_myopic.studies.nmpc`): one step per robust-myopic cycle with the
input held for it — the same decision rate and the same number of decisions; a decision every
``ε`` would triple its feedback rate, one more advantage, so it does not get one. It decides at
the start of each cycle from the latest observation (robust-myopic first probes for a cycle,
then decides, so the NMPC also acts one cycle earlier). Robustness to the observation error is
a scenario tree over the offset of the current estimate: true state = observed + ``p``, ``p``
every combination of ``{0, -Δ, +Δ}`` on the components with error (Example 1: ``x2``, 3
scenarios; the unicycle: both position components, 9 — its ±0.01 rad heading error is not in
the tree), robust horizon 1; every scenario keeps its true position ``radius + margin`` from the
obstacle's centre at every collocation point (hard) — Example 1's half-disk as the disk that
contains it (the path passes above it, where the two coincide) — and pays the squared distance
of its true position to the goal per step; Example 1 adds the squared velocity (weight 10,
every step and at the horizon's end: a damped arrival instead of a 6.7 m overshoot). The tree's
vertices are not the whole box: with a disk obstacle the constraint is not convex in ``p``, so
an offset inside the box is not proved safe (the standard multi-stage approximation), and
IPOPT is a local solver of a non-convex program (a local optimum is all it certifies).
Horizons: Example 1 20 steps (30 s), the unicycle 10 (45 s); finite elements per step 3 and
6, so check points are ≤ 0.33 s / 0.5 s apart (a straight chord between them at the top
speeds, ≈ 10 m/s and 2.2 m/s, dips ≤ 0.1 m / 0.04 m into the disk: below the 0.3 m / 0.1 m
margins).

**Arrival** (both scenes, both controllers): the first time the true position comes within
``e + ARRIVAL_MARGIN_M`` (0.5 m) of the goal, in cycles from ``t = 0``
(:func:`~robust_myopic.studies.scenarios.unicycle.arrival_cycles`; ``scenario unicycle``'s
notion, applied to Example 1 too). **Decision time**: per decision, robust-myopic's recorded
wall time (the run record's per-cycle times), the NMPC's wall time of the guess and
``mpc.make_step`` (IPOPT, MUMPS). A failed IPOPT solve holds the previous input and is counted
(``solver_failures``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import positive_float, positive_int
from ..errors import InvalidParameterError
from ..sim.record import RunRecord
from ..solvers import check_formulation
from .compare_scenes import SCENES, CompareScene, compare_scene
from .nmpc import NMPCController, import_do_mpc
from .nmpc_loop import run_nmpc
from .scenarios.unicycle import ARRIVAL_MARGIN_M, arrival_cycles

__all__ = ["CONTROLLERS", "DEFAULT_ERRORS", "ERROR_MODELS", "FAILURE_STATUSES",
           "MODEL_ADVANTAGE", "QUICK", "SCENES", "SEEDED", "CompareRun", "check_compare",
           "compare_plan", "compare_row", "compare_runs", "compare_summary"]

#: The controllers compared (``robust-myopic`` needs no extra).
CONTROLLERS = ("robust-myopic", "do-mpc")
#: Default observation-error bounds e per scene (scene units).
DEFAULT_ERRORS: dict[str, tuple[float, ...]] = {"example1": (0.5, 1.5),
                                                "unicycle": (0.3, 0.6, 1.0)}
#: Default error models.
ERROR_MODELS = ("constant", "uniform")
#: The error models whose draws depend on the seed (the others run once per error).
SEEDED = ("uniform", "random-walk")
#: The ``--quick`` sizes (CI): one error per scene, one seed, short runs.
QUICK: dict[str, Any] = {"errors": {"example1": (0.5,), "unicycle": (0.6,)}, "seeds": 1,
                         "cycles": {"example1": 16, "unicycle": 8}}
#: What do-mpc is given that robust-myopic is not, in words (``compare.json``).
MODEL_ADVANTAGE = (
    "do-mpc is given the true model of the plant: the same equations the simulator integrates "
    "(Example 1's double integrator, the unicycle's look-ahead point with its 12 m nose), "
    "transcribed to CasADi and integrated by collocation over its whole horizon (30 s / 45 s). "
    "robust-myopic knows no dynamics: each cycle it learns a local control-affine model from "
    "m + 1 probe inputs observed with error, looks ahead only with that model (8 s / 6 s), "
    "and is given the scenes' side information only (Lipschitz constants of the unknown drift "
    "and gain and, for the unicycle, that its point's velocity turns with its heading; not "
    "the model).")


def check_compare(
    scenes: Sequence[str] = SCENES, errors: Mapping[str, Sequence[float]] | None = None,
    error_models: Sequence[str] = ERROR_MODELS, seed: int = 0, seeds: int = 3,
    cycles: int | Mapping[str, int] | None = None, controllers: Sequence[str] = CONTROLLERS,
    formulation: str = "box-socp",
) -> dict[str, Any]:
    """The checked arguments of :func:`compare_runs` (needs no extra).

    ``errors`` and ``cycles`` (one count for every scene, or per scene) may name only scenes
    that are run; a scene without its own takes :data:`DEFAULT_ERRORS` and its configuration's
    cycles. Returns a dictionary of ``scenes``, ``errors`` and ``cycles`` (per scene; None: the
    scene's), ``error_models``, ``seeds`` (the seed list), ``controllers``, ``formulation``.

    Raises
    ------
    InvalidParameterError
        An unknown or repeated scene, controller or error model; errors for a scene not run;
        a negative error; a negative seed or fewer than one seed or cycle; an unknown
        formulation (:class:`~robust_myopic.errors.UnknownFormulationError`).
    NonFiniteError
        A NaN or infinite error.
    """
    from ..sim.observation import check_error_model

    chosen = _distinct(scenes, "scenes", SCENES)
    given = _per_scene(errors, "errors", chosen)
    counts = _per_scene(cycles if cycles is None or isinstance(cycles, Mapping)
                        else dict.fromkeys(chosen, cycles), "cycles", chosen)
    per_scene = {}
    for name in chosen:
        values = [positive_float(e, f"errors of {name}", allow_zero=True)
                  for e in given.get(name, DEFAULT_ERRORS[name])]
        if not values:
            raise InvalidParameterError(f"errors of {name} is empty; give at least one e >= 0")
        per_scene[name] = tuple(values)
    models = [check_error_model(m) for m in error_models]
    if not models or len(set(models)) != len(models):
        raise InvalidParameterError(f"error_models must be distinct and not empty, got {models}")
    first = positive_int(seed, "seed", minimum=0)
    count = positive_int(seeds, "seeds")
    check_formulation(formulation)
    return {"scenes": chosen, "errors": per_scene, "error_models": tuple(models),
            "seeds": tuple(range(first, first + count)),
            "cycles": {n: None if counts.get(n) is None else positive_int(counts[n], "cycles")
                       for n in chosen},
            "controllers": _distinct(controllers, "controllers", CONTROLLERS),
            "formulation": formulation}


def _per_scene(values: Mapping[str, Any] | None, name: str, chosen: Sequence[str]
               ) -> dict[str, Any]:
    """``values`` by scene, naming only scenes that are run."""
    if values is not None and not isinstance(values, Mapping):
        raise InvalidParameterError(f"{name} must map scene names to values, got {values!r}")
    given = dict(values or {})
    extra = sorted(set(given) - set(chosen))
    if extra:
        raise InvalidParameterError(f"{name} were given for {extra}, which is not among the "
                                    f"scenes run {list(chosen)}; add it to scenes or drop it")
    return given


def _distinct(values: Sequence[str], name: str, valid: Sequence[str]) -> tuple[str, ...]:
    """``values`` checked: each one of ``valid``, no repeat, at least one."""
    items = tuple(values)
    unknown = [v for v in items if v not in valid]
    if unknown or not items or len(set(items)) != len(items):
        raise InvalidParameterError(f"{name} must be distinct names among {list(valid)}, got "
                                    f"{list(items)}")
    return items


@dataclass(frozen=True)
class CompareRun:
    """One run of the study: the scene, the controller, the error it met and its record."""

    scene: str
    controller: str
    error: float
    error_model: str
    seed: int | None
    record: RunRecord
    cycle_duration: float


def compare_plan(args: Mapping[str, Any]) -> list[tuple[str, float, str, int | None]]:
    """``(scene, e, error model, seed)`` of the runs of checked arguments
    (:func:`check_compare`): perfect observations once for ``e = 0``, a deterministic model
    (constant, adversarial) once per error (seed None), a seeded one once per seed."""
    plan: list[tuple[str, float, str, int | None]] = []
    for name in args["scenes"]:
        for e in args["errors"][name]:
            if e == 0.0:
                plan.append((name, 0.0, "perfect", None))
                continue
            for model in args["error_models"]:
                plan.extend((name, e, model, s)
                            for s in (args["seeds"] if model in SEEDED else [None]))
    return plan


def compare_runs(
    scenes: Sequence[str] = SCENES, errors: Mapping[str, Sequence[float]] | None = None,
    error_models: Sequence[str] = ERROR_MODELS, seed: int = 0, seeds: int = 3,
    cycles: int | Mapping[str, int] | None = None, controllers: Sequence[str] = CONTROLLERS,
    formulation: str = "box-socp", on_run: Callable[[CompareRun], None] | None = None,
) -> list[CompareRun]:
    """Run every scene, error, error model and seed with each controller (arguments as
    :func:`check_compare`; ``on_run`` is called after each run).

    Raises
    ------
    MissingExtraError
        ``do-mpc`` among the controllers without the ``[compare]`` extra (before any run).
    """
    args = check_compare(scenes, errors, error_models, seed, seeds, cycles, controllers,
                         formulation)
    if "do-mpc" in args["controllers"]:
        import_do_mpc()
    scenes_ = {n: compare_scene(n, args["cycles"][n]) for n in args["scenes"]}
    runs: list[CompareRun] = []
    for name, e, model, s in compare_plan(args):
        scene = scenes_[name]
        used = "constant" if model == "perfect" else model  # e = 0: perfect whatever the name
        k = args["seeds"][0] if s is None else s  # a deterministic model ignores its seed
        for controller in args["controllers"]:
            record = (scene.robust(e, used, k, args["formulation"])
                      if controller == "robust-myopic" else _nmpc_run(scene, e, used, k))
            runs.append(CompareRun(name, controller, e, model, s, record,
                                   scene.cycle_duration))
            if on_run is not None:
                on_run(runs[-1])
    return runs


def _nmpc_run(scene: CompareScene, error: float, error_model: str, seed: int) -> RunRecord:
    """The NMPC with tree bound ``Δ = e`` on the scene's plant, errors and cycles."""
    cfg = scene.config
    return run_nmpc(NMPCController(scene.nmpc, error), scene.plant, scene.x0, cfg.cycles,
                    eps=cfg.eps, position_index=[0, 1], target=scene.target,
                    obstacle=cfg.obstacle(), observation=scene.observation(error, error_model,
                                                                           seed),
                    fine_steps=cfg.fine_steps,
                    labels={"scenario": scene.name, "error": error, "delta": error,
                            "parameters": cfg.to_dict()})


#: Cycle statuses counted as ``solver_failures``: no usable decision from the solver.
FAILURE_STATUSES = ("solver_error", "decision_error")


def compare_row(run: CompareRun) -> dict[str, Any]:
    """The row of one run (fields documented in ``docs/outputs.md``, ``compare``)."""
    rec = run.record
    ms = rec.decision_times() * 1e3
    radius = run.error + ARRIVAL_MARGIN_M
    summary = rec.summary()
    return {
        "scene": run.scene, "controller": run.controller, "error_model": run.error_model,
        "error": run.error, "delta": run.error, "seed": run.seed,
        "collided": bool(rec.collided), "min_clearance": float(rec.min_clearance),
        "final_distance": float(rec.final_distance), "arrival_radius_m": radius,
        "arrival_cycles": arrival_cycles(rec, radius, run.cycle_duration),
        "decision_ms_median": float(np.median(ms)) if ms.size else None,
        "decision_ms_p95": float(np.percentile(ms, 95)) if ms.size else None,
        "cycles": len(rec.cycles), "fallback_cycles": summary["fallback_cycles"],
        "solver_failures": sum(c.status in FAILURE_STATUSES for c in rec.cycles),
        "setup_s": rec.parameters.get("setup_s"), "wall_time_s": float(rec.wall_time_s),
        "status": rec.status,
    }


def compare_summary(runs: Sequence[CompareRun]) -> list[dict[str, Any]]:
    """Per scene and controller: runs, collisions, the least clearance, final distance median
    and max, arrived runs, arrival median and max, decision time median and p95 over every
    decision of the group, solver failures and fallback cycles."""
    out = []
    for scene, controller in dict.fromkeys((r.scene, r.controller) for r in runs):
        group = [r for r in runs if (r.scene, r.controller) == (scene, controller)]
        rows = [compare_row(r) for r in group]
        ms = np.concatenate([r.record.decision_times() for r in group]) * 1e3
        arrived = [row["arrival_cycles"] for row in rows if row["arrival_cycles"] is not None]
        final = [row["final_distance"] for row in rows]
        out.append({
            "scene": scene, "controller": controller, "runs": len(rows),
            "collisions": sum(row["collided"] for row in rows),
            "min_clearance": min(row["min_clearance"] for row in rows),
            "final_distance_median": float(np.median(final)),
            "final_distance_max": float(np.max(final)), "arrived": len(arrived),
            "arrival_cycles_median": float(np.median(arrived)) if arrived else None,
            "arrival_cycles_max": float(np.max(arrived)) if arrived else None,
            "decision_ms_median": float(np.median(ms)) if ms.size else None,
            "decision_ms_p95": float(np.percentile(ms, 95)) if ms.size else None,
            "solver_failures": sum(row["solver_failures"] for row in rows),
            "fallback_cycles": sum(row["fallback_cycles"] for row in rows),
        })
    return out
