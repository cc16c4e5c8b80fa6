"""Conic formulations of the robust step, compiled once with cvxpy and re-solved per cycle."""

from .base import ConicFormulation
from .box_socp import BoxSOCP
from .cutting_set import CuttingSet
from .ellipsoid_sdp import EllipsoidSDP
from .ellipsoid_socp import EllipsoidSOCP

__all__ = ["BoxSOCP", "ConicFormulation", "CuttingSet", "EllipsoidSDP", "EllipsoidSOCP"]
