"""Obstacle sets B: balls, half-spaces, half-balls (half-disks), polytopes and unions.

Every obstacle is a union of convex *pieces*; each piece is an intersection of
balls ``‖p - c‖ <= R`` and half-spaces ``n·p >= b`` (``n`` a unit vector). That
one representation serves the simulator (exact signed distance, segment tests),
the exact robust solver (a convex feasibility problem per piece) and the conic
formulations (a separating half-space per piece).
"""

from __future__ import annotations

from .base import Obstacle
from .convex import Ball, ConvexObstacle, HalfBall, HalfSpace
from .polytope import Polytope, glideslope_guard, glideslope_height
from .union import Union, obstacle_from_dict, ring_of_balls

__all__ = [
    "Ball",
    "ConvexObstacle",
    "HalfBall",
    "HalfSpace",
    "Obstacle",
    "Polytope",
    "Union",
    "glideslope_guard",
    "glideslope_height",
    "obstacle_from_dict",
    "ring_of_balls",
]
