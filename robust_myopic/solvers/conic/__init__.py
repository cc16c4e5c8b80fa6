"""Conic formulations of the robust step, compiled once with cvxpy and re-solved per cycle.

Each formulation module registers itself (:func:`~robust_myopic.solvers.registry.\
register_formulation`, one line at its end); the imports below are in registration order,
which :func:`~robust_myopic.solvers.registry.formulations_tagged` keeps.
"""

# registration order (ruff's sort would change it)
from .base import ConicFormulation  # noqa: I001
from .box_socp import BoxSOCP
from .ellipsoid_socp import EllipsoidSOCP
from .ellipsoid_sdp import EllipsoidSDP
from .cutting_set import CuttingSet

__all__ = ["BoxSOCP", "ConicFormulation", "CuttingSet", "EllipsoidSDP", "EllipsoidSOCP"]
