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
surface point in the direction of the paper's ``r_f`` and the obstacle centre
the surface point in the direction of the paper's centre, moved 4.7 m below
the surface — as the paper's centre lies 4.7 m below the real surface.

The paper omits the input bound, probe size, ``t_max`` and initial velocity;
the choices here (:class:`AsteroidConfig`) and why are documented there and
in the README. The controller computes ``t_go`` from a local plane of the map
at the landing site (the area-weighted mesh normal within 10 m): the predicted
constant-input path's first crossing of that plane.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..._validate import FloatArray, positive_float
from ...controller import MyopicController
from ...errors import InvalidParameterError
from ...goodness import LandingTerm, ObstacleRepulsion, Term
from ...goodness.landing import outward_axis
from ...obstacles import Ball, Obstacle, Union, glideslope_guard, ring_of_balls
from ...side_information import SideInformation
from ...sim.plant.gravity import PolyhedronGravity
from ...sim.plant.lander import AsteroidLander, spin_rate
from ...sim.plant.shape import ShapeModel, ellipsoid_mesh, load_obj
from ...sim.record import RunRecord
from ...sim.simulate import CycleEvent, run_closed_loop
from ..audit import audit_run
from .common import config_dict, scenario_controller, scenario_observation, warn_guarantee

__all__ = ["AsteroidConfig", "AsteroidScene", "aim_axis", "approach_guard", "asteroid_controller",
           "build_scene", "gravity_gradient_bound", "landing_side_information",
           "perturbed_asteroid", "run_asteroid"]

PAPER_R0 = (200.0, -100.0, 330.0)
PAPER_TARGET = (-26.0, 0.0, 243.0)
PAPER_OBSTACLE = (14.0, -23.0, 250.0)


@dataclass(frozen=True)
class AsteroidConfig:
    """Parameters of the landing scenario.

    Choices the paper leaves open (and why):

    * ``u_max = 0.02`` m/s² per axis — about 250 times Bennu's surface gravity
      (8e-5 m/s²), enough to land from 90 m in a few minutes of 8 s cycles;
    * ``probe_size = 0.002`` m/s² (10 % of the bound): probe effects stay
      small next to the learned signal over 2 s;
    * ``t_max = 300`` s: the longest predicted flight accepted for ``t_go``;
    * ``v0 = 0`` in the rotating frame (co-rotating hover at ``r0``);
    * path check: the flown 8 s cycle plus a 24 s continuation, 4 samples per
      probe, 0.5 m margin. The paper's point check at ``t' = 16`` s is kept;
      the continuation is the viability check: with 0.02 m/s² a 15 m
      deflection takes ~40 s, and 16 s of foresight let the lander reach
      states from which no input avoids the obstacle;
    * ``t_go`` from the map (the predicted path's first crossing of the mesh)
      with the landing-time rule of :meth:`LandingTerm.resolve_time`
      (earliest reachable time within half the input bound).

    ``approach_ring = (distance, radius, count)`` (default None, off; not in the
    paper) adds to the *controller's* obstacle a ring of ``count`` balls of
    ``radius`` centred ``distance`` from the site in its local plane
    (:func:`~robust_myopic.obstacles.ring_of_balls`): no consistent trajectory
    may cross it, so the final approach comes down steeply through the corridor
    about the site's normal and a vertical observation error moves the
    touchdown little (``formulations/landing.md``). The simulator's obstacle is
    unchanged: the ring is an approach constraint, not terrain. Superseded by
    ``approach_guard`` (a ring is a wall a low lander cannot climb).

    ``approach_guard = (apex_radius, slope, height)`` (default ``(2, 1, 4)``; not
    in the paper; None turns it off) adds to the *robust* controller's obstacle the glideslope guard
    of :func:`approach_guard` — a funnel about the site, sized by the controller's
    Δ: no consistent trajectory may meet the ground around the site outside the
    apex circle, so the robust lander lands within about ``apex_radius`` of the
    site whatever its observation error (``formulations/landing.md``). The
    nominal controller keeps the paper's goodness and obstacle (Δ = 0: its
    touchdown is not uncertain). The simulator's obstacle is unchanged.

    ``aim_depth`` (default 1; 0 is the paper's aim, not in the paper): the
    *robust* controller's landing term aims ``aim_depth · Δ`` below the site
    along the aim axis. A consistent trajectory may run up to Δ above the observed
    one; aimed at the site itself, a lander whose observations put it on the
    surface (an error that flips sign near the site, the adversarial model)
    hovers up to Δ above the ground. Aiming below drives every consistent
    trajectory into the surface. The reported landing error is still measured
    from the site.

    ``aim_axis`` (default ``"error"``; not in the paper): the *robust*
    controller's aim axis and landing-error frame (:func:`aim_axis`). ``"error"``:
    the axis of the observation error (``error_component``), and the landing error
    measured in the oblique frame of that axis and the site's plane
    (``LandingTerm(axis=...)``): the consistent trajectories differ by a shift
    along the axis, which moves none of their crossings of the plane along it, so
    the worst case is the certain crossing plus the uncertain distance along the
    axis. With the Euclidean error (``"normal"``, the aim before) the worst case is
    the highest consistent position, best directly above the aim — which puts the
    lowest one ``2 Δ sin θ`` off the site's axis on a site whose normal is tilted by
    θ from the error axis (22° on the Nolan mesh's site), into the glideslope
    guard, and a lander with an exact worst case hovered there at Δ = 8 m.

    ``side_information`` (default True; not in the paper): the robust controller is given
    the lander's side information (:func:`landing_side_information`) — the Coriolis and
    centrifugal constants from the spin rate and a gravity-gradient bound over the flight
    region from the controller's body model, times ``gradient_safety`` (default 2) — and
    certifies the flown path against the consistent set inflated by the model-error radius
    (``formulations/model-error.md``). False: the certificate covers observation error on
    an exactly control-affine model only (the truth leaves it).
    """

    r0: tuple[float, float, float] = PAPER_R0
    v0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    target: tuple[float, float, float] | None = None
    obstacle_center: tuple[float, float, float] | None = None
    obstacle_radius: float = 15.0
    GM: float = 4.892
    spin_period_h: float = 4.296057
    eps: float = 2.0
    u_max: float = 0.02
    probe_size: float = 0.002
    t_max: float = 300.0
    tau: float = 15000.0
    path_samples: int = 4
    continuation: float = 24.0
    margin: float = 0.5
    cycles: int = 120
    fine_steps: int = 8
    error_component: int = 2
    shape_path: str | None = None
    shape_units: str = "km"
    ellipsoid_subdivisions: int = 3
    site_tolerance: float = 0.5
    t_go: str = "map"
    approach_ring: tuple[float, float, int] | None = None
    approach_guard: tuple[float, float, float] | None = (2.0, 1.0, 4.0)
    aim_depth: float = 1.0
    aim_axis: str = "error"
    rtol: float = 1e-10
    formulation_options: dict[str, Any] = field(default_factory=dict)
    side_information: bool = True
    gradient_safety: float = 2.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return config_dict(self)

    @property
    def horizon(self) -> float:
        """``t' = 2 (m + 1) ε`` (the paper's collision-prediction time)."""
        return 2 * 4 * self.eps


@dataclass(frozen=True, eq=False)
class AsteroidScene:
    """The body, its gravity and the placed start, landing site and obstacle."""

    r0: np.ndarray
    shape: ShapeModel
    gravity: PolyhedronGravity
    omega: float
    target: np.ndarray
    site_normal: np.ndarray
    obstacle: Ball
    body: str


def build_scene(config: AsteroidConfig | None = None) -> AsteroidScene:
    """Load or generate the body and place the scenario on it (with checks).

    Raises
    ------
    MeshError, InvalidParameterError
        Malformed mesh / unknown units; non-positive GM or spin period; the
        landing site farther than ``site_tolerance`` from the surface (the
        message gives the distance); the initial position inside the body.
    """
    cfg = config or AsteroidConfig()
    omega = spin_rate(cfg.spin_period_h)
    positive_float(cfg.GM, "GM")
    r0 = np.asarray(cfg.r0, dtype=float)
    if cfg.shape_path is None:
        shape = ellipsoid_mesh(subdivisions=cfg.ellipsoid_subdivisions, name="bennu-ellipsoid")
        target = cfg.target or tuple(shape.ray_surface_point(PAPER_TARGET))
        # the paper's geometry relative to its landing site, carried to this body's site
        shift = np.asarray(target) - np.asarray(PAPER_TARGET)
        if cfg.r0 == PAPER_R0:
            r0 = r0 + shift
        if cfg.obstacle_center is None:
            center = np.asarray(PAPER_OBSTACLE) + shift
        else:
            center = np.asarray(cfg.obstacle_center, dtype=float)
        body = "default ellipsoid (Bennu-sized)"
    else:
        shape = load_obj(Path(cfg.shape_path), cfg.shape_units)
        target = cfg.target or PAPER_TARGET
        center = np.asarray(cfg.obstacle_center or PAPER_OBSTACLE, dtype=float)
        body = shape.name
    target_arr = np.asarray(target, dtype=float)
    off = float(shape.surface_distance(target_arr[None])[0])
    if off > cfg.site_tolerance:
        raise InvalidParameterError(
            f"landing site {target_arr.tolist()} is {off:.3f} m from the surface (tolerance "
            f"{cfg.site_tolerance} m); give a site on the body or raise site_tolerance"
        )
    if shape.contains(r0[None])[0]:
        raise InvalidParameterError(f"initial position r0 = {r0.tolist()} is inside the body")
    gap = float(shape.surface_distance(center[None])[0])
    if gap > cfg.obstacle_radius:
        warnings.warn(
            f"the obstacle (centre {center.tolist()}, radius {cfg.obstacle_radius} m) does not "
            f"touch the surface: its centre is {gap:.1f} m from it", stacklevel=2,
        )
    return AsteroidScene(
        r0=r0,
        shape=shape,
        gravity=PolyhedronGravity(shape, GM=cfg.GM),
        omega=omega,
        target=target_arr,
        site_normal=shape.local_normal(target_arr),
        obstacle=Ball(center, cfg.obstacle_radius),
        body=body,
    )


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
    return scenario_controller(config, terms, obstacle, 3, controller, delta, formulation,
                               solver, side_information=side)


#: Gravity-gradient bounds already sampled, by body model (mesh digest, GM, heights).
_GRADIENT_BOUNDS: dict[tuple[str, float, tuple[float, ...]], float] = {}


def gravity_gradient_bound(config: AsteroidConfig, scene: AsteroidScene,
                           heights: Sequence[float] = (0.5, 2.0, 8.0, 32.0)) -> float:
    """The largest gravity-gradient norm ``‖∇²U‖`` (1/s²) sampled over the flight region of the
    controller's body model.

    The body model is the controller's map (``scene.shape``, the mesh it computes ``t_go``
    on) with the stated ``GM`` at constant density — built here as its own polyhedron
    field, not read from the simulator's truth. The flight region is every point at least
    ``heights[0]`` (the path margin) above the surface. The gradient's entries are harmonic
    outside the body and vanish far away, so its norm (subharmonic) peaks on the region's
    inner boundary: the samples are the face centroids lifted by each of ``heights`` along
    their normals (:meth:`PolyhedronGravity.hessian`, exact at each sample). Sampled,
    not proven between samples: the scenario multiplies it by ``gradient_safety``, and the
    audit checks the result against the truth.
    """
    digest = hashlib.blake2b(scene.shape.vertices.tobytes() + scene.shape.faces.tobytes(),
                             digest_size=16).hexdigest()
    key = (digest, float(config.GM), tuple(float(h) for h in heights))
    if key not in _GRADIENT_BOUNDS:
        model = PolyhedronGravity(scene.shape, GM=config.GM)
        centers = scene.shape.triangles.mean(axis=1)
        normals = scene.shape.face_normals
        pts = np.concatenate([centers + h * normals for h in heights])
        hess = model.hessian(pts)
        _GRADIENT_BOUNDS[key] = float(np.max(np.abs(np.linalg.eigvalsh(hess))))
    return _GRADIENT_BOUNDS[key]


def landing_side_information(config: AsteroidConfig, scene: AsteroidScene) -> SideInformation:
    """The lander's side information, derived from the spin rate and the body model.

    Blocks (position, velocity). ``ṙ = v``: drift ``[[0, 1], [L_r, L_v]]`` with
    ``L_v = 2ω`` (the Coriolis term ``-2ω × v`` has Jacobian norm exactly ``2ω``) and
    ``L_r = ω² + s·Γ`` (the centrifugal term's Jacobian ``diag(ω², ω², 0)`` plus the gravity
    gradient bound ``Γ`` of :func:`gravity_gradient_bound` times the safety factor
    ``s = gradient_safety``); the thrust enters with the constant gain ``[0; I]`` (gain 0).
    """
    safety = positive_float(config.gradient_safety, "gradient_safety")
    gamma = gravity_gradient_bound(config, scene)
    w = scene.omega
    return SideInformation(
        [[0.0, 1.0], [w * w + safety * gamma, 2.0 * w]], blocks=[[0, 1, 2], [3, 4, 5]],
        source=(f"lander: omega = {w:.6g} rad/s (Coriolis 2 omega, centrifugal omega^2), "
                f"gravity gradient {gamma:.4g} 1/s^2 sampled on the body model x {safety:g}"))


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
    warn_guarantee(controller, float(error), delta)
    model = scenario_observation(error, error_model, 6, cfg.error_component,
                                 scn.obstacle.center, [0, 1, 2], seed)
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
