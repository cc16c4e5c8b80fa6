"""The unicycle reach-avoid scene: a robot with GPS-like position noise steers past a disk.

The truth is :class:`~robust_myopic.sim.plant.unicycle.Unicycle`: the state is the point
``p`` a look-ahead ``L`` ahead of the axle and the heading ``θ``, the inputs are the forward
speed ``v`` and the point's sideways speed ``s = L ω``. The controller never sees the
dynamics; it learns ``ṗ`` from probes with the first-order predictor on ``p``.

The scene (:class:`UnicycleConfig`; every value is a documented choice):

* start ``p = (0, 0)`` heading along +x at rest; goal ``(40, 0)``; a disk of radius 4 m at
  ``(20, 1)`` — the straight line to the goal crosses it, so the robot must pass beside it.
* ``v ∈ [-1, 2]`` m/s, ``s ∈ [-1, 1]`` m/s; look-ahead ``L = 12`` m: a long nose turns the
  heading slowly (``ω = s / L``), so the local model ``G(θ)`` changes slowly and a window of
  cycles can be learned from (8 m arrives later, see below). The body trails ``L`` behind the
  steered point; :func:`axle_clearance` reports the axle's clearance beside the point's.
* ``ε = 1.5`` s, probes a centred simplex of radius 0.8 m/s (3 probes, a 4.5 s cycle): the
  probes' displacements (about 1 m apart) must stand out of the noise (±e per sample). The
  probes leave ``s ∈ [-0.31, 0.31]`` m/s for the decision.
* goodness: distance to the goal at a 6 s look-ahead plus the disk's repulsion
  (``τ = 5``); hard constraint: the disk (margin 0.1 m) at the predicted point and along the
  flown path (4 samples per probe).
* observations: position with iid error of bound ``e`` per component, heading with
  ±0.01 rad (a compass; the controller unwraps it, ``angles=[2]``, so a sensor reading
  ``(-π, π]`` works too); the robust controller's set is a ``Box`` of ``(Δ, Δ, 0.01)``.
* the robust controller states the unicycle's side information (:data:`UNICYCLE`, derived:
  Lipschitz 1 of ``G`` in ``θ``, and the point's velocity is a body-frame velocity turned by
  the heading, ``rotation=(0, 1, 2)``), carries its set across cycles (``memory=True``) and
  identifies its model over the last 16 cycles (``model_window=16``): one cycle's quotient
  is uncertain by ``2e / ε`` (0.4–1.3 m/s, of the order of the robot's speed), the window's
  model set narrows it because every sample constrains the same body-frame model
  (:mod:`robust_myopic.model_rotation`: the samples are turned back by their observed
  headings, so the heading's change over the window costs only the compass's error).

How it was chosen: a grid of 48 designs (``L`` 8 / 12 / 16, ``ε`` 1 / 1.5 s, probes 0.5 /
0.8 m/s, windows 8 / 16, look-ahead 4 / 6 s) at seed 0, then 5 seeds of the best; anisotropic
probes (smaller in ``s``) widen the usable ``s`` range but arrive later relative to perfect
observations. The outcomes are on the scenarios results page (``docs/results/scenarios.md``)
and, for the scans, in ``CHANGELOG.md``.

Arrival (:func:`arrival_cycles`) is the first time the true point comes within a radius of
the goal, in cycles; the reference is the same robust controller with perfect observations.
The collision judge is the steered point ``p`` (the simulator's); the axle's clearance, which
trails ``L`` behind, is reported beside it (:func:`axle_clearance`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...controller import MyopicController
from ...goodness import Goodness, ObstacleRepulsion, TargetDistance
from ...inputs import InputBox
from ...obstacles import Ball
from ...prediction import FirstOrderPredictor
from ...probing import ProbeDesign
from ...side_information import SideInformation
from ...sim.observation import ObservationModel, PerfectObservation, make_error_model
from ...sim.plant.unicycle import Unicycle
from ...sim.record import RunRecord
from ...sim.simulate import CycleEvent, run_closed_loop
from ...uncertainty import Box
from ..audit import audit_run
from .common import config_dict, controller_uncertainty, quiet_if, warn_guarantee

__all__ = ["ARRIVAL_MARGIN_M", "UNICYCLE", "UnicycleConfig", "arrival_cycles", "axle_clearance",
           "run_unicycle", "unicycle_controller", "unicycle_observation"]

#: A run has arrived when its true position comes within ``e + ARRIVAL_MARGIN_M`` of the goal
#: (in the scene's position units; ``scenario NAME`` and ``compare`` use it).
ARRIVAL_MARGIN_M = 0.5

#: The unicycle's side information, derived (not tuned): ``f = 0``; the position rows of ``G``
#: are the rotation ``R(θ)`` (Lipschitz 1 in ``θ`` for the operator norm:
#: ``‖R(θ) - R(θ')‖ = 2 |sin((θ - θ') / 2)| <= |θ - θ'|``); the heading row is constant, and
#: ``ṗ = R(θ) (v, s)`` turns a state-independent body-frame velocity (``rotation``).
UNICYCLE = SideInformation(
    0.0, [[0.0, 1.0], [0.0, 0.0]], blocks=[[0, 1], [2]], rotation=(0, 1, 2),
    source="unicycle look-ahead point: f = 0, G(θ) = [R(θ); (0, 1/L)] (Lipschitz 1 in θ)")


@dataclass(frozen=True)
class UnicycleConfig:
    """Parameters of the unicycle scene (defaults documented in the module docstring)."""

    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal: tuple[float, float] = (40.0, 0.0)
    obstacle_center: tuple[float, float] = (20.0, 1.0)
    obstacle_radius: float = 4.0
    lookahead: float = 12.0
    speed_range: tuple[float, float] = (-1.0, 2.0)
    side_speed: float = 1.0
    eps: float = 1.5
    probe_size: float = 0.8
    side_probe_size: float = 0.8
    horizon: float = 6.0
    path_samples: int = 4
    margin: float = 0.1
    tau: float = 5.0
    heading_error: float = 0.01
    cycles: int = 50
    fine_steps: int = 8
    memory: bool = True
    model_window: int = 16
    formulation_options: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return config_dict(self)

    def obstacle(self) -> Ball:
        """The disk."""
        return Ball(self.obstacle_center, self.obstacle_radius)

    @property
    def cycle_duration(self) -> float:
        """Seconds per cycle (3 probes of ``eps``)."""
        return 3.0 * self.eps


def unicycle_controller(
    config: UnicycleConfig, controller: str = "robust", delta: float | None = None,
    formulation: str = "box-socp", solver: str | None = None,
    memory: bool | None = None, model_window: int | None = None,
) -> MyopicController:
    """The nominal or robust controller of the scene.

    Parameters
    ----------
    config : UnicycleConfig
    controller : {"nominal", "robust"}
    delta : float, optional
        Bound Δ of the position error (robust only; required); the heading's is
        ``config.heading_error`` (0 when ``delta`` is 0: the perfect-observation reference).
    formulation, solver : str
    memory, model_window : optional
        Override the configuration's (robust only; the nominal controller has neither).
    """
    # checks the controller name and delta; the box itself also bounds the heading
    robust = controller_uncertainty(controller, delta, 3, 0) is not None
    d = float(delta or 0.0)
    box = Box([d, d, config.heading_error if d else 0.0]) if robust else None
    goodness = Goodness(
        [TargetDistance(config.goal), ObstacleRepulsion(config.obstacle_center, config.tau)],
        horizon=config.horizon, obstacle=config.obstacle(), constraint="point",
        path_check=True, path_samples=config.path_samples, margin=config.margin)
    lo, hi = config.speed_range
    return MyopicController(
        goodness, InputBox([lo, -config.side_speed], [hi, config.side_speed]),
        ProbeDesign(ProbeDesign.simplex(2, 1.0).offsets
                    * [config.probe_size, config.side_probe_size]),
        config.eps, FirstOrderPredictor([0, 1]),
        formulation=formulation, uncertainty=box, solver=solver,
        formulation_options=dict(config.formulation_options) or None,
        side_information=UNICYCLE if robust else None,
        memory=robust and bool(config.memory if memory is None else memory),
        model_window=(int(config.model_window if model_window is None else model_window)
                      if robust else 1),
        initial_u=[0.0, 0.0],
        angles=[2],  # a compass's heading may be read in (-π, π]
    )


def run_unicycle(
    config: UnicycleConfig | None = None, *, controller: str = "robust", error: float = 0.0,
    delta: float | None = None, error_model: str = "uniform", formulation: str = "box-socp",
    solver: str | None = None, seed: int = 0, memory: bool | None = None,
    model_window: int | None = None, on_cycle: Callable[[CycleEvent], None] | None = None,
    audit: bool = True,
) -> RunRecord:
    """Run the scene once (see :func:`unicycle_controller` for the controller's parameters).

    ``error`` is the bound ``e`` of the position error (0: perfect observations; the heading's
    is then 0 too), drawn by ``error_model`` with ``seed``. The record's ``parameters`` hold
    the configuration; the audit (default on) checks the truth against every certified set.
    """
    cfg = config or UnicycleConfig()
    ctrl = unicycle_controller(cfg, controller, delta, formulation, solver, memory,
                               model_window)
    warned = warn_guarantee(controller, float(error), delta)
    model = unicycle_observation(cfg, error, error_model, seed)
    plant = Unicycle(cfg.lookahead)
    with quiet_if(warned):
        record = run_closed_loop(
            plant, ctrl, cfg.start, cfg.cycles, position_index=[0, 1], target=cfg.goal,
            obstacle=cfg.obstacle(), observation=model, fine_steps=cfg.fine_steps,
            on_cycle=on_cycle,
            labels={"scenario": "unicycle", "controller": controller,
                    "formulation": formulation, "error_model": model.name,
                    "error": float(error), "delta": None if delta is None else float(delta),
                    "parameters": {**cfg.to_dict(), "memory": ctrl.memory,
                                   "model_window": ctrl.model_window}})
    if audit:
        record.audit = audit_run(record, plant).summary()
    return record


def unicycle_observation(config: UnicycleConfig, error: float, error_model: str = "uniform",
                         seed: int = 0) -> ObservationModel:
    """The scene's observation model: perfect when ``error`` is 0, else ``error_model`` with
    bound ``e`` on each position component and ``config.heading_error`` on the heading."""
    if error == 0.0:
        return PerfectObservation(3)
    return make_error_model(error_model, [error, error, config.heading_error], seed=seed,
                            center=config.obstacle_center, components=[0, 1])


def arrival_cycles(record: RunRecord, radius: float, cycle_duration: float) -> float | None:
    """Cycles until the true point first comes within ``radius`` of the goal (None: never)."""
    distance = np.linalg.norm(record.positions - record.target, axis=1)
    hit = np.flatnonzero(distance <= radius)
    return None if hit.size == 0 else float(record.times[hit[0]] / cycle_duration)


def axle_clearance(record: RunRecord, config: UnicycleConfig) -> float:
    """Least clearance of the axle (``L`` behind the steered point) from the disk, over the
    recorded true states (m; negative: inside)."""
    axle = Unicycle(config.lookahead).axle(record.states)
    gap = np.linalg.norm(axle - np.asarray(config.obstacle_center), axis=1)
    return float(gap.min() - config.obstacle_radius)
