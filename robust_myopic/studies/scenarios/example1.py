"""Example 1 of the paper: a planar double integrator avoiding a half-disk.

Dynamics ``x1' = x3, x2' = x4, x3' = u1, x4' = u2`` (truth, never seen by the
controller); obstacle ``B = {(x1 - 50)² + x2² <= 15², x2 >= 0}``; target the
origin; goodness ``-‖r_p - r_f‖² - τ/‖r_p - r_B‖²`` with ``τ = 150`` and
``r_B = (50, 0)``.

The paper gives neither the initial state, the input set, ε, the probe size
nor the look-ahead. The defaults here (:class:`Example1Config`) and why:

* ``x0 = (100, 30, 0, 0)``: at rest, 100 m from the target; the straight line
  to the target clips the top of the half-disk, so the path must bend *over*
  it (errors on ``x2`` that make the agent believe it is higher than it is
  then push the true path into B, as in the paper's Fig. s2).
* ``U = [-1, 1]²`` m/s²; ``ε = 0.5`` s; probes a centred regular simplex of
  radius 0.1 m/s² (3 probes, a 1.5 s cycle).
* look-ahead ``horizon = 8`` s for the terms and the option-(i) point: the
  myopic choice then behaves like a well-damped PD law (time constant ≈ the
  horizon), so speeds stay below ≈ 8 m/s.
* flown-path check with 8 samples per probe plus a 6.5 s continuation (so
  the checked path spans the 8 s horizon), and a 0.3 m margin: the margin
  covers chords between check samples at the obstacle's corners; the
  continuation keeps the next cycle feasible (without it the agent can end a
  cycle at the margin heading inward faster than 1 m/s² can turn it).
* 40 cycles (60 s).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from ...controller import MyopicController
from ...goodness import ObstacleRepulsion, TargetDistance, Term
from ...obstacles import HalfBall
from ...side_information import SideInformation
from ...sim.plant.systems import DoubleIntegrator
from ...sim.record import RunRecord
from ...sim.simulate import CycleEvent, run_closed_loop
from ..audit import audit_run
from .common import (
    config_dict,
    quiet_if,
    scenario_controller,
    scenario_observation,
    warn_guarantee,
)

__all__ = ["DOUBLE_INTEGRATOR", "Example1Config", "example1_controller", "perturbed_example1",
           "run_example1"]

#: Example 1's side information: ``ṙ = v``, ``v̇ = u`` — the drift ``(v, 0)`` changes with
#: the velocity only in the position rows (Lipschitz 1, the kinematics the mechanical
#: predictor models exactly) and the gain ``[0; I]`` is constant. Derived, not tuned: the
#: model-error radius is exactly zero.
DOUBLE_INTEGRATOR = SideInformation([[0.0, 1.0], [0.0, 0.0]], blocks=[[0, 1], [2, 3]],
                                    source="double integrator: f = (v, 0), G = [0; I]")


@dataclass(frozen=True)
class Example1Config:
    """Parameters of Example 1 (defaults documented in the module docstring)."""

    x0: tuple[float, float, float, float] = (100.0, 30.0, 0.0, 0.0)
    target: tuple[float, float] = (0.0, 0.0)
    obstacle_center: tuple[float, float] = (50.0, 0.0)
    obstacle_radius: float = 15.0
    tau: float = 150.0
    u_max: float = 1.0
    eps: float = 0.5
    probe_size: float = 0.1
    horizon: float = 8.0
    path_samples: int = 8
    continuation: float = 6.5
    margin: float = 0.3
    cycles: int = 40
    fine_steps: int = 16
    error_component: int = 1
    formulation_options: dict[str, Any] = field(default_factory=dict)
    memory: bool = False
    model_window: int = 1

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return config_dict(self)

    def obstacle(self) -> HalfBall:
        """The half-disk B."""
        return HalfBall(self.obstacle_center, self.obstacle_radius, normal=[0.0, 1.0])


def perturbed_example1(
    start_offset: Sequence[float], obstacle_offset: Sequence[float], obstacle_radius: float,
    cycles: int | None = None, formulation_options: dict[str, Any] | None = None,
) -> Example1Config:
    """Example 1 with the start moved by ``start_offset`` (x1, x2), the obstacle centre moved
    along x1 by ``obstacle_offset[0]`` and radius ``obstacle_radius`` (a campaign draw)."""
    base = Example1Config()
    return replace(
        base,
        x0=(base.x0[0] + start_offset[0], base.x0[1] + start_offset[1], 0.0, 0.0),
        obstacle_center=(base.obstacle_center[0] + obstacle_offset[0], 0.0),
        obstacle_radius=float(obstacle_radius),
        cycles=cycles or base.cycles,
        formulation_options=dict(formulation_options or {}),
    )


def example1_controller(
    config: Example1Config,
    controller: str = "nominal",
    delta: float | None = None,
    formulation: str = "sampling",
    solver: str | None = None,
) -> MyopicController:
    """The nominal or robust controller of Example 1.

    Parameters
    ----------
    config : Example1Config
    controller : {"nominal", "robust"}
    delta : float, optional
        Bound Δ of the observation error on ``x2`` (robust only; required).
    formulation, solver : str
        Formulation name and numerical solver.

    The robust controller states the double integrator's side information
    (:data:`DOUBLE_INTEGRATOR`): its model error is exactly zero, so the certified set is
    the consistent set itself (``ρ = 0``) and the certificate covers the plant.
    """
    terms: list[Term] = [TargetDistance(config.target),
                         ObstacleRepulsion(config.obstacle_center, config.tau)]
    side = DOUBLE_INTEGRATOR if controller == "robust" else None
    return scenario_controller(config, terms, config.obstacle(), 2, controller, delta,
                               formulation, solver, side_information=side)


def run_example1(
    config: Example1Config | None = None,
    *,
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
    """Run Example 1 once.

    Parameters
    ----------
    config : Example1Config, optional
    controller : {"nominal", "robust"}
    error : float
        Size ``e`` of the observation error on ``x2`` (0: perfect observations).
    delta : float, optional
        Bound Δ given to the robust controller.
    error_model : str
        ``"constant"`` (the paper), ``"uniform"``, ``"random-walk"`` or
        ``"adversarial"``.
    formulation, solver : str
    seed : int
        Seed of random error models.
    on_cycle : callable, optional
        Called with a :class:`~robust_myopic.sim.simulate.CycleEvent` after every decision.
    audit : bool, optional
        Audit the truth against every certified set (:func:`~robust_myopic.studies.audit.
        audit_run`, default True): the record's summary gains the ``audit_*`` fields.
    """
    cfg = config or Example1Config()
    ctrl = example1_controller(cfg, controller, delta, formulation, solver)
    obstacle = cfg.obstacle()
    warned = warn_guarantee(controller, float(error), delta)
    model = scenario_observation(error, error_model, 4, cfg.error_component,
                                 cfg.obstacle_center, [0, 1], seed)
    plant = DoubleIntegrator(2)
    with quiet_if(warned):  # the label warning above says it; the simulator's would repeat it
        record = run_closed_loop(
            plant, ctrl, cfg.x0, cfg.cycles, position_index=[0, 1], target=cfg.target,
            obstacle=obstacle, observation=model, fine_steps=cfg.fine_steps, on_cycle=on_cycle,
            labels={
                "scenario": "example1", "controller": controller, "formulation": formulation,
                "error_model": model.name, "error": float(error),
                "delta": None if delta is None else float(delta), "parameters": cfg.to_dict(),
            },
        )
    if audit:
        record.audit = audit_run(record, plant).summary()
    return record
