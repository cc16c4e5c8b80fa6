"""The landing scenario's configuration and scene: the body, its gravity, the placed start,
landing site and obstacle (the controller and the run: :mod:`.asteroid`)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..._validate import positive_float
from ...errors import InvalidParameterError
from ...obstacles import Ball
from ...sim.plant.gravity import PolyhedronGravity
from ...sim.plant.lander import spin_rate
from ...sim.plant.shape import ShapeModel, ellipsoid_mesh, load_obj
from .common import config_dict

__all__ = ["PAPER_OBSTACLE", "PAPER_R0", "PAPER_TARGET", "AsteroidConfig", "AsteroidScene",
           "build_scene"]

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
    an exactly control-affine model only (the truth leaves it). ``side_covers`` (default
    ``"flown"``; ``"all"`` also inflates the look-ahead point and the continuation) is the
    side information's ``covers``. ``memory`` (default True; not in the paper): the robust
    controller carries its consistent set across cycles (:mod:`robust_myopic.memory`), widened
    by the same side information — only with the side information, which keeps it sound
    (``side_information=False`` turns memory off too); ``model_window`` (default 1) the cycles
    its model is identified from (:mod:`robust_myopic.model_memory`).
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
    side_covers: str = "flown"
    memory: bool = True
    model_window: int = 1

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
