"""Sensing: observation-error models and the uncertainty sets the robust controller uses."""

from .observation import (
    Adversarial,
    ConstantBias,
    ObservationModel,
    PerfectObservation,
    RandomWalk,
    UniformNoise,
    make_error_model,
)
from .uncertainty import Bias, Box, Ellipsoid, Generator, UncertaintySet

__all__ = [
    "Adversarial",
    "Bias",
    "Box",
    "ConstantBias",
    "Ellipsoid",
    "Generator",
    "ObservationModel",
    "PerfectObservation",
    "RandomWalk",
    "UncertaintySet",
    "UniformNoise",
    "make_error_model",
]
