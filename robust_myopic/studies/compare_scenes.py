"""The scenes of ``robust-myopic compare`` as both controllers meet them: Example 1 and the
unicycle reach-avoid scene, each with the true plant both are simulated on, the NMPC's view of
it (:class:`~robust_myopic.studies.nmpc.NMPCScene`: the plant's own equations, the scene's
goal, obstacle, margin, input box and cycle) and the scene's own error model and robust run.

The NMPC's horizons and discretisation (the design: :mod:`robust_myopic.studies.compare`):
Example 1 20 steps of 1.5 s with 3 finite elements each, its half-disk as the disk containing
it, the squared velocity weighted 10 at every step and at the horizon's end (a damped arrival:
with the position cost alone the NMPC passed the target at 4.6 m/s and overshot it by 6.7 m;
weight 10 arrives at 15 cycles instead of 11, without overshoot); the unicycle (first order: it
stops when its input does) 10 steps of 4.5 s with 6 elements each.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from ..errors import InvalidParameterError
from ..sim.plant.systems import DoubleIntegrator, LinearSystem
from ..sim.plant.unicycle import Unicycle
from ..sim.record import RunRecord
from .nmpc import NMPCScene
from .scenarios.common import scenario_observation
from .scenarios.example1 import Example1Config, run_example1
from .scenarios.unicycle import UnicycleConfig, run_unicycle, unicycle_observation

__all__ = ["SCENES", "CompareScene", "compare_scene", "linear_dynamics", "unicycle_dynamics"]

#: The scenes compared.
SCENES = ("example1", "unicycle")


@dataclass(frozen=True)
class CompareScene:
    """One scene as both controllers meet it.

    Attributes
    ----------
    name : str
    config : Example1Config or UnicycleConfig
    plant : Plant
        The truth both are simulated on.
    nmpc : NMPCScene
        What the NMPC is given (the plant's equations, the scene's data).
    observation : callable
        ``(error, error_model, seed) -> ObservationModel``: the scene's own error model.
    robust : callable
        ``(error, error_model, seed, formulation) -> RunRecord``: the scene's robust run, Δ = e.
    x0, target : tuple of float
    """

    name: str
    config: Any
    plant: Any
    nmpc: NMPCScene
    observation: Callable[[float, str, int], Any]
    robust: Callable[[float, str, int, str], RunRecord]
    x0: tuple[float, ...]
    target: tuple[float, ...]

    @property
    def cycle_duration(self) -> float:
        """Seconds per cycle, ``(m + 1) ε``."""
        return float(self.nmpc.t_step)


def linear_dynamics(plant: LinearSystem) -> Callable[[Any, Any, Any], Any]:
    """``ẋ = A x + B u + w`` of a linear plant as a CasADi expression builder."""
    A, B, w = plant.A.copy(), plant.B.copy(), plant.w.copy()
    return lambda ca, x, u: ca.mtimes(ca.DM(A), x) + ca.mtimes(ca.DM(B), u) + ca.DM(w)


def unicycle_dynamics(plant: Unicycle) -> Callable[[Any, Any, Any], Any]:
    """``ṗ = R(θ) u``, ``θ̇ = u_2 / L`` of the unicycle's look-ahead point (CasADi)."""
    L = float(plant.lookahead)

    def rhs(ca: Any, x: Any, u: Any) -> Any:
        c, s = ca.cos(x[2]), ca.sin(x[2])
        return ca.vertcat(c * u[0] - s * u[1], s * u[0] + c * u[1], u[1] / L)

    return rhs


def _example1(cycles: int | None) -> CompareScene:
    cfg = Example1Config()
    cfg = cfg if cycles is None else replace(cfg, cycles=cycles)
    plant = DoubleIntegrator(2)
    nmpc = NMPCScene(
        "example1", 4, 2, linear_dynamics(plant), (0, 1), (cfg.error_component,), cfg.target,
        cfg.obstacle_center, cfg.obstacle_radius, cfg.margin, (-cfg.u_max,) * 2,
        (cfg.u_max,) * 2, 3 * cfg.eps, horizon=20, elements=3,
        terminal_weights=(0.0, 0.0, 10.0, 10.0), state_weights=(0.0, 0.0, 10.0, 10.0))
    return CompareScene(
        "example1", cfg, plant, nmpc,
        lambda e, m, s: scenario_observation(e, m, 4, cfg.error_component,
                                             cfg.obstacle_center, [0, 1], s),
        lambda e, m, s, f: run_example1(cfg, controller="robust", error=e, delta=e,
                                        error_model=m, formulation=f, seed=s),
        cfg.x0, cfg.target)


def _unicycle(cycles: int | None) -> CompareScene:
    cfg = UnicycleConfig()
    cfg = cfg if cycles is None else replace(cfg, cycles=cycles)
    plant = Unicycle(cfg.lookahead)
    lo, hi = cfg.speed_range
    nmpc = NMPCScene(
        "unicycle", 3, 2, unicycle_dynamics(plant), (0, 1), (0, 1), cfg.goal,
        cfg.obstacle_center, cfg.obstacle_radius, cfg.margin, (lo, -cfg.side_speed),
        (hi, cfg.side_speed), cfg.cycle_duration, horizon=10, elements=6,
        terminal_weights=(0.0, 0.0, 0.0))
    return CompareScene(
        "unicycle", cfg, plant, nmpc,
        lambda e, m, s: unicycle_observation(cfg, e, m, s),
        lambda e, m, s, f: run_unicycle(cfg, controller="robust", error=e, delta=e,
                                        error_model=m, formulation=f, seed=s),
        cfg.start, cfg.goal)


def compare_scene(name: str, cycles: int | None = None) -> CompareScene:
    """The scene ``name`` (one of :data:`SCENES`), with ``cycles`` if given.

    Raises
    ------
    InvalidParameterError
        An unknown scene.
    """
    builders = {"example1": _example1, "unicycle": _unicycle}
    if name not in builders:
        raise InvalidParameterError(f"unknown scene {name!r}; compare runs the scenes "
                                    f"{list(SCENES)}")
    return builders[name](cycles)
