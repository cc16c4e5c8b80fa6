"""Job ``robust-myopic asteroid``: the paper's Bennu landing (section "Simulation")."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from .._validate import positive_float, positive_int
from ..errors import InvalidParameterError
from ..obstacles import ring_of_balls
from ..plotting import plot_landing, plot_memory
from ..sim.observation import check_error_model
from ..sim.record import RunRecord
from ..solvers import check_formulation
from ..studies.scenarios.asteroid import AsteroidConfig, AsteroidScene, build_scene, run_asteroid
from ..studies.scenarios.asteroid import aim_axis as scenario_aim_axis
from .common import finish_runs_job, guarantee_warnings

__all__ = ["TABLE_COLUMNS", "asteroid_job"]

TABLE_COLUMNS = (
    "error", "controller", "formulation", "status", "collided", "min_clearance",
    "landed", "landing_error", "time_to_land_s", "cycles", "solve_time_median_s", "wall_time_s",
)


def _checked_ring(approach_ring: Sequence[float]) -> tuple[float, float, int]:
    """``(distance, radius, count)`` of an approach guard, checked (errors name the field)."""
    if len(approach_ring) != 3:
        raise InvalidParameterError(
            f"approach_ring must be (distance, radius, count), got {list(approach_ring)}")
    d, r, k = (float(v) for v in approach_ring)
    if k != int(k):
        raise InvalidParameterError(f"approach_ring count must be a whole number, got {k}")
    ring_of_balls(np.zeros(3), np.array([0.0, 0.0, 1.0]), d, r, int(k))  # checks the values
    return d, r, int(k)


def _checked_guard(approach_guard: Sequence[float] | str) -> tuple[float, float, float] | None:
    """``(apex_radius, slope, height)`` of the glideslope guard, or None for ``"off"``."""
    if isinstance(approach_guard, str):
        if approach_guard != "off":
            raise InvalidParameterError(
                f"approach_guard must be (apex_radius, slope, height) or 'off', got "
                f"{approach_guard!r}")
        return None
    if len(approach_guard) != 3:
        raise InvalidParameterError(
            f"approach_guard must be (apex_radius, slope, height), got {list(approach_guard)}")
    apex, slope, height = (positive_float(v, f"approach_guard {name}") for v, name in
                           zip(approach_guard, ("apex_radius", "slope", "height"), strict=True))
    return apex, slope, height


def _landing_figures(runs: Sequence[RunRecord], formulations: Sequence[str],
                     scene: AsteroidScene, out: Path, component: int) -> list[str]:
    """Per formulation: the perfect, nominal and robust landings over the body, and the
    consistent set of state ``component`` over time when the robust lander carried it (file
    names)."""
    figures: list[str] = []
    V, F = scene.shape.vertices, scene.shape.faces
    for f in formulations:
        mine = [r for r in runs if r.formulation == f]
        groups = {
            "perfect": [r for r in mine if not r.error],
            "nominal": [r for r in mine if r.error and r.controller == "nominal"],
            "robust": [r for r in mine if r.error and r.controller == "robust"],
        }
        for name, recs in groups.items():
            if recs:
                path = plot_landing(recs, V, F, out / f"asteroid_{f}_{name}.png",
                                    f"{scene.body}: {name} ({f})")
                figures.append(path.name)
        if any(c.consistent_set for r in groups["robust"] for c in r.cycles):
            figures.append(plot_memory(groups["robust"], component,
                                       out / f"asteroid_{f}_memory.png",
                                       f"{scene.body}: the consistent set with memory ({f})"
                                       ).name)
    return figures


def _configured(cfg: AsteroidConfig, shape: str | None, shape_units: str,
                approach_ring: Sequence[float] | None,
                approach_guard: Sequence[float] | str | None, aim_depth: float | None,
                aim_axis: str | None, side_information: bool | None, memory: bool | None,
                model_window: int) -> AsteroidConfig:
    """The configuration with the job's options applied (each checked)."""
    if shape is not None:
        cfg = replace(cfg, shape_path=str(shape), shape_units=shape_units)
    if approach_ring is not None:
        cfg = replace(cfg, approach_ring=_checked_ring(approach_ring))
    if approach_guard is not None:
        cfg = replace(cfg, approach_guard=_checked_guard(approach_guard))
    if aim_depth is not None:
        cfg = replace(cfg, aim_depth=positive_float(aim_depth, "aim_depth", allow_zero=True))
    if aim_axis is not None:
        cfg = replace(cfg, aim_axis=aim_axis)
    if side_information is not None:
        cfg = replace(cfg, side_information=bool(side_information))
    if memory is not None:
        cfg = replace(cfg, memory=bool(memory))
    if model_window != 1:
        cfg = replace(cfg, model_window=positive_int(model_window, "model_window"))
    return cfg


def asteroid_job(
    out: Path,
    *,
    errors: Sequence[float] = (1.0, 2.0, 3.0, 4.0),
    delta_ratio: float = 2.0,
    formulations: Sequence[str] = ("sampling",),
    shape: str | None = None,
    shape_units: str = "km",
    error_model: str = "constant",
    approach_ring: Sequence[float] | None = None,
    approach_guard: Sequence[float] | str | None = None,
    aim_depth: float | None = None,
    aim_axis: str | None = None,
    side_information: bool | None = None,
    memory: bool | None = None,
    model_window: int = 1,
    config: AsteroidConfig | None = None,
    command: str = "asteroid",
    echo: bool = True,
) -> dict[str, Any]:
    """For each formulation: perfect observations, then nominal and robust (Δ = ratio·e) runs.

    Writes ``out/summary.json`` (runs with ``landing_error`` and ``wall_time_s``),
    per-run records in ``out/runs/`` and, per formulation, the three figures
    ``asteroid_<formulation>_{perfect,nominal,robust}.png``; when the robust lander carries its
    consistent set across cycles (``memory``; None: the configuration's, on with side
    information) also ``asteroid_<formulation>_memory.png``.
    """
    errs = [positive_float(e, "errors") for e in errors]
    ratio = positive_float(delta_ratio, "delta_ratio")
    check_error_model(error_model)
    for f in formulations:
        check_formulation(f)
    cfg = _configured(config or AsteroidConfig(), shape, shape_units, approach_ring,
                      approach_guard, aim_depth, aim_axis, side_information, memory,
                      model_window)
    scene = build_scene(cfg)
    scenario_aim_axis(cfg, scene)  # a bad aim axis fails before the first run
    out = Path(out)
    runs: list[RunRecord] = []
    jobs = [(f, kind, e) for f in formulations
            for kind, e in [("nominal", 0.0)] + [(k, e) for e in errs for k in ("nominal",
                                                                               "robust")]]
    with tqdm(total=len(jobs), desc="asteroid", disable=not echo, leave=False) as bar, \
            guarantee_warnings(echo) as notes:
        for f, kind, e in jobs:
            rec = run_asteroid(cfg, scene=scene, controller=kind, error=e,
                               delta=ratio * e if kind == "robust" else None,
                               error_model=error_model, formulation=f)
            rec.save(out / "runs", f"{len(runs):02d}_asteroid_{f}_{kind}_e{e:g}")
            runs.append(rec)
            bar.update()
    figures = _landing_figures(runs, formulations, scene, out, cfg.error_component)
    rows = [r.summary() for r in runs]
    for row in rows:  # a landing that never happened is a failure to report, not a success
        if row["landed"] is False and not row["collided"]:
            note = (f"{row['controller']} run e = {row['error']:g} m ({row['formulation']}) did "
                    f"not land within its {cfg.cycles} cycles ({row['status']})")
            notes.append(note)
            if echo:
                print(f"warning: {note}", file=sys.stderr)
    parameters = {
        **cfg.to_dict(), "errors": errs, "delta_ratio": ratio, "formulations": list(formulations),
        "error_model": error_model, "body": scene.body, "r0_used": scene.r0.tolist(),
        "target_used": scene.target.tolist(),
        "obstacle_center_used": scene.obstacle.center.tolist(),
        "site_normal": scene.site_normal.tolist(),
    }
    return finish_runs_job(out, command, parameters, rows, figures, notes, TABLE_COLUMNS, echo)
