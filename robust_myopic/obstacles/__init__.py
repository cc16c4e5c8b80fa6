"""Obstacle sets B: balls, half-spaces, half-balls (half-disks), polytopes and unions.

Every obstacle is a union of convex *pieces*; each piece is an intersection of
balls ``‖p - c‖ <= R`` and half-spaces ``n·p >= b`` (``n`` a unit vector). That
one representation serves the simulator (exact signed distance, segment tests),
the exact robust solver (a convex feasibility problem per piece) and the conic
formulations (a separating half-space per piece).
"""

from __future__ import annotations

from .convex import Ball, ConvexObstacle, HalfBall, HalfSpace, Obstacle
from .polytope import Polytope
from .scenes import glideslope_guard, glideslope_height, ring_of_balls
from .serialize import obstacle_from_dict
from .union import Union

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
