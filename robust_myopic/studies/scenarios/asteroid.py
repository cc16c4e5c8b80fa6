"""The paper's OSIRIS-REx landing at Bennu (section "Simulation").

Truth: a constant-density polyhedron (Werner & Scheeres) of a shape model with
``GM = 4.892 m³/s²`` in the body-fixed frame rotating at ``ω = 2π/4.296057 h``
(paper eq. "moddyn", ``p = 0``), integrated with DOP853; touchdown when the true
path crosses the mesh, collision when it enters the obstacle ball above the
surface.

Paper values: ``r0 = [200, -100, 330]`` m, ``r_f = [-26, 0, 243]`` m (vertex 5 of
the Nolan 2013 radar model), obstacle ball centre ``[14, -23, 250]`` m with
``R = 15`` m, ``ε = 2`` s, ``m = 3`` inputs with 4 probes (8 s cycle), ``τ = 15000``,
collision check at ``t' = t + 2(m+1)ε``. On the default body (a generated
triaxial ellipsoid with Bennu's size, see
:func:`~robust_myopic.sim.plant.shape.ellipsoid_mesh`) the landing site is the
surface point in the direction of the paper's ``r_f``, and the paper's start and obstacle
centre keep their offsets from the paper's site, carried to this site (``build_scene``).

The paper omits the input bound, probe size, ``t_max`` and initial velocity;
the choices here (:class:`AsteroidConfig`) and why are documented there and
in ``docs/guide/bennu.md``. The controller computes ``t_go`` from a local plane of the map
at the landing site (the area-weighted mesh normal within 10 m): the predicted
constant-input path's first crossing of that plane.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..._validate import FloatArray, positive_float
from ...controller import MyopicController
from ...errors import InvalidParameterError
from ...goodness import LandingTerm, ObstacleRepulsion, Term
from ...goodness.landing import outward_axis
from ...obstacles import Obstacle, Union, glideslope_guard, ring_of_balls
from ...side_information import SideInformation
from ...sim.plant.lander import AsteroidLander
from ...sim.record import RunRecord
from ...sim.simulate import CycleEvent, run_closed_loop
from ..audit import audit_run
from .asteroid_scene import (
    PAPER_OBSTACLE,
    PAPER_R0,
    PAPER_TARGET,
    AsteroidConfig,
    AsteroidScene,
    build_scene,
)
from .common import quiet_if, scenario_controller, scenario_observation, warn_guarantee
from .lander_side import body_gradient_bound, lander_side_information

__all__ = ["AsteroidConfig", "AsteroidScene", "aim_axis", "approach_guard", "asteroid_controller",
           "build_scene", "gravity_gradient_bound", "landing_side_information",
           "perturbed_asteroid", "run_asteroid"]


def asteroid_controller(
    config: AsteroidConfig, scene: AsteroidScene, controller: str = "nominal",
    delta: float | None = None, formulation: str = "sampling", solver: str | None = None,
) -> MyopicController:
    """The nominal or robust landing controller (robust: a box of radius Δ on z)."""
    aim = scene.target
    axis = None
    if controller == "robust":
        axis = aim_axis(config, scene)
        if config.aim_depth:
            depth = positive_float(config.aim_depth, "aim_depth", allow_zero=True) * float(
                delta or 0.0)
            aim = scene.target - depth * axis
    terms: list[Term] = [
        LandingTerm(aim, scene.site_normal, config.t_max, t_min=config.horizon,
                    surface=scene.shape if config.t_go == "map" else None,
                    axis=None if config.aim_axis == "normal" else axis),
        ObstacleRepulsion(scene.obstacle.center, config.tau, time=config.horizon),
    ]
    obstacle: Obstacle = scene.obstacle
    if config.approach_ring is not None:
        distance, radius, count = config.approach_ring
        ring = ring_of_balls(scene.target, scene.site_normal, distance, radius, int(count))
        obstacle = Union([scene.obstacle, ring])
    if config.approach_guard is not None and controller == "robust":
        obstacle = Union([obstacle, approach_guard(config, scene, float(delta or 0.0))])
    side = (landing_side_information(config, scene)
            if config.side_information and controller == "robust" else None)
    if side is None and (config.memory or config.model_window > 1):
        # memory is sound on this plant only with the model-error bound of its side information
        config = replace(config, memory=False, model_window=1)
    return scenario_controller(config, terms, obstacle, 3, controller, delta, formulation,
                               solver, side_information=side)


def gravity_gradient_bound(config: AsteroidConfig, scene: AsteroidScene) -> float:
    """The largest gravity gradient ``‖∇²U‖`` (1/s²) of the controller's body model over the
    flight region (:func:`~robust_myopic.studies.scenarios.lander_side.body_gradient_bound`
    on the map ``scene.shape`` with ``config.GM``)."""
    return body_gradient_bound(scene.shape, config.GM)


def landing_side_information(config: AsteroidConfig, scene: AsteroidScene) -> SideInformation:
    """The lander's side information (:func:`~robust_myopic.studies.scenarios.lander_side.
    lander_side_information`): the spin rate and the body model's gravity-gradient bound
    times ``config.gradient_safety``."""
    safety = positive_float(config.gradient_safety, "gradient_safety")
    return lander_side_information(scene.omega, gravity_gradient_bound(config, scene), safety,
                                   covers=config.side_covers)


def aim_axis(config: AsteroidConfig, scene: AsteroidScene) -> FloatArray:
    """The unit direction along which the robust landing term's aim lies below the site.

    ``config.aim_axis = "error"`` (default): the state axis the observation error and the
    robust set lie on (``error_component``), signed to point out of the surface — the
    consistent trajectories differ by a shift along it, so a consistent set whose observed
    position comes down the line through the site along this axis meets the site's plane at
    the site whichever of them is the truth. ``"normal"``: the site's local normal (the aim
    before; on a site whose normal is tilted by θ from the error axis, the lowest consistent
    position then sits ``Δ sin θ`` off the site's axis, beyond the guard's apex circle once
    that exceeds ``apex_radius``, and a lander with an exact worst case hovers).

    Raises
    ------
    InvalidParameterError
        An ``aim_axis`` other than ``"error"`` or ``"normal"``, or an error axis parallel
        to the site's plane.
    """
    if config.aim_axis == "normal":
        return np.asarray(scene.site_normal, dtype=float)
    if config.aim_axis != "error":
        raise InvalidParameterError(
            f"aim_axis must be 'error' or 'normal', got {config.aim_axis!r}")
    if not 0 <= config.error_component < 3:
        raise InvalidParameterError(
            f"aim_axis='error' needs the error on a position component (0, 1 or 2), got "
            f"error_component={config.error_component}; give aim_axis='normal'")
    try:
        return outward_axis(np.eye(3)[config.error_component], scene.site_normal)
    except InvalidParameterError as exc:
        raise InvalidParameterError(
            f"the error axis {config.error_component} cannot carry the aim ({exc}); give "
            f"aim_axis='normal'") from exc


def approach_guard(config: AsteroidConfig, scene: AsteroidScene, delta: float) -> Union:
    """The glideslope guard of ``config.approach_guard = (apex_radius, slope, height)`` for a
    robust controller with bound ``delta``.

    :func:`~robust_myopic.obstacles.glideslope_guard` about the site: steep (``slope``)
    from the apex circle up to ``height``, then a ramp (``far_slope``) that passes
    ``delta + margin + 2`` m below the start in the site's plane coordinates — so the
    whole consistent set at the start is clear of it, and the lander meets no wall —
    out to 20 m beyond the start's distance from the axis. The ramp's slope is capped
    at half of ``slope``.

    Raises
    ------
    InvalidParameterError
        A non-positive size or slope, or a start inside the guard's knee.
    """
    if config.approach_guard is None or len(config.approach_guard) != 3:
        raise InvalidParameterError(
            f"approach_guard must be (apex_radius, slope, height), got {config.approach_guard}")
    apex, slope, height = (float(v) for v in config.approach_guard)
    for name, value in (("apex_radius", apex), ("slope", slope), ("height", height)):
        positive_float(value, f"approach_guard {name}")
    rel = scene.r0 - scene.target
    h0 = float(rel @ scene.site_normal)
    ell0 = float(np.linalg.norm(rel - h0 * scene.site_normal))
    knee_at = apex + height / slope
    if ell0 <= knee_at:
        raise InvalidParameterError(
            f"the start is {ell0:.1f} m from the site's axis, inside the guard's knee at "
            f"{knee_at:.1f} m; give a smaller apex_radius or height, or a larger slope")
    far = (h0 - delta - config.margin - 2.0 - height) / (ell0 - knee_at)
    return glideslope_guard(scene.target, scene.site_normal, apex, slope, height,
                            extent=ell0 + 20.0, far_slope=min(far, 0.5 * slope))


def perturbed_asteroid(
    start_offset: Sequence[float], obstacle_offset: Sequence[float], obstacle_radius: float,
    cycles: int | None = None, formulation_options: dict[str, Any] | None = None,
) -> AsteroidConfig:
    """The default-body landing with the paper's geometry carried to the body's site, the start
    moved by ``start_offset`` (3-D), the obstacle centre moved horizontally by
    ``obstacle_offset`` (2-D) and radius ``obstacle_radius`` (a campaign draw)."""
    base = AsteroidConfig()
    shift = build_scene(base).target - np.asarray(PAPER_TARGET)
    center = np.asarray(PAPER_OBSTACLE) + shift
    center[:2] += np.asarray(obstacle_offset, dtype=float)
    r0 = np.asarray(PAPER_R0) + shift + np.asarray(start_offset, dtype=float)
    return replace(
        base,
        r0=(float(r0[0]), float(r0[1]), float(r0[2])),
        obstacle_center=(float(center[0]), float(center[1]), float(center[2])),
        obstacle_radius=float(obstacle_radius),
        cycles=cycles or base.cycles,
        formulation_options=dict(formulation_options or {}),
    )


def run_asteroid(
    config: AsteroidConfig | None = None,
    *,
    scene: AsteroidScene | None = None,
    controller: str = "nominal",
    error: float = 0.0,
    delta: float | None = None,
    error_model: str = "constant",
    formulation: str = "sampling",
    solver: str | None = None,
    seed: int = 0,
    on_cycle: Callable[[CycleEvent], None] | None = None,
    audit: bool = True,
) -> RunRecord:
    """Run one landing; ``error`` is the observation error on z (m).

    With ``audit`` (default True) the truth is audited against every certified set,
    continuation included (:func:`~robust_myopic.studies.audit.audit_run` with the plant):
    the record's summary gains the ``audit_*`` fields.
    """
    cfg = config or AsteroidConfig()
    scn = scene or build_scene(cfg)
    ctrl = asteroid_controller(cfg, scn, controller, delta, formulation, solver)
    plant = AsteroidLander(scn.gravity, scn.omega, rtol=cfg.rtol, atol=1e-9)
    warned = warn_guarantee(controller, float(error), delta)
    model = scenario_observation(error, error_model, 6, cfg.error_component,
                                 scn.obstacle.center, [0, 1, 2], seed)
    with quiet_if(warned):  # the label warning above says it; the simulator's would repeat it
        record = run_closed_loop(
            plant, ctrl, np.concatenate([scn.r0, cfg.v0]), cfg.cycles,
            position_index=[0, 1, 2], target=scn.target, obstacle=scn.obstacle,
            observation=model, fine_steps=cfg.fine_steps, stop_on_collision=True,
            surface=scn.shape, on_cycle=on_cycle,
            labels={
                "scenario": "asteroid", "controller": controller, "formulation": formulation,
                "error_model": model.name, "error": float(error),
                "delta": None if delta is None else float(delta),
                "parameters": {**cfg.to_dict(), "body": scn.body, "r0_used": scn.r0.tolist(),
                               "target_used": scn.target.tolist(),
                               "obstacle_center_used": scn.obstacle.center.tolist()},
            },
        )
    if audit:
        record.audit = audit_run(record, plant).summary()
    return record
