"""Scenarios with the paper's parameters and documented choices."""

from collections.abc import Sequence
from typing import Any

from ...errors import InvalidParameterError
from ...sim.record import RunRecord
from .asteroid import (
    AsteroidConfig,
    AsteroidScene,
    asteroid_controller,
    build_scene,
    perturbed_asteroid,
    run_asteroid,
)
from .example1 import Example1Config, example1_controller, perturbed_example1, run_example1

#: Scenario name -> (perturbed configuration, one run).
_SCENARIOS: dict[str, tuple[Any, Any]] = {
    "example1": (perturbed_example1, run_example1),
    "asteroid": (perturbed_asteroid, run_asteroid),
}


def _entry(name: str) -> tuple[Any, Any]:
    if name not in _SCENARIOS:
        raise InvalidParameterError(
            f"unknown scenario {name!r}; valid scenarios are {sorted(_SCENARIOS)}")
    return _SCENARIOS[name]


def perturbed_config(
    name: str, start_offset: Sequence[float], obstacle_offset: Sequence[float],
    obstacle_radius: float, cycles: int | None = None,
    formulation_options: dict[str, Any] | None = None,
) -> Example1Config | AsteroidConfig:
    """The configuration of scenario ``name`` with a campaign draw's perturbations."""
    result: Example1Config | AsteroidConfig = _entry(name)[0](
        start_offset, obstacle_offset, obstacle_radius, cycles, formulation_options)
    return result


def run_scenario(name: str, config: Example1Config | AsteroidConfig, **kwargs: Any) -> RunRecord:
    """One run of scenario ``name`` (keywords of :func:`run_example1` / :func:`run_asteroid`)."""
    record: RunRecord = _entry(name)[1](config, **kwargs)
    return record

__all__ = [
    "AsteroidConfig",
    "AsteroidScene",
    "Example1Config",
    "asteroid_controller",
    "build_scene",
    "example1_controller",
    "perturbed_asteroid",
    "perturbed_config",
    "perturbed_example1",
    "run_asteroid",
    "run_example1",
    "run_scenario",
]
