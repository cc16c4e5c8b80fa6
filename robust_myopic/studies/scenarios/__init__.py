"""Scenarios with the paper's parameters and documented choices."""

from .asteroid import AsteroidConfig, AsteroidScene, asteroid_controller, build_scene, run_asteroid
from .example1 import Example1Config, example1_controller, run_example1

__all__ = [
    "AsteroidConfig",
    "AsteroidScene",
    "Example1Config",
    "asteroid_controller",
    "build_scene",
    "example1_controller",
    "run_asteroid",
    "run_example1",
]
