"""Truth models (dynamics, later gravity and shape). Never imported by the controller."""

from .systems import ControlAffineSystem, DoubleIntegrator, LinearSystem, Plant

__all__ = ["ControlAffineSystem", "DoubleIntegrator", "LinearSystem", "Plant"]
