"""Obstacles from their JSON description (:meth:`~robust_myopic.obstacles.base.Obstacle.to_dict`).

Apart from the shapes so that no shape module imports another to rebuild it.
"""

from __future__ import annotations

from ..errors import InvalidParameterError
from .convex import Ball, ConvexObstacle, HalfBall, HalfSpace, Obstacle
from .polytope import Polytope
from .union import Union

__all__ = ["obstacle_from_dict"]


def obstacle_from_dict(data: dict[str, object]) -> Obstacle:
    """Rebuild an obstacle from :meth:`Obstacle.to_dict` output."""
    kind = data.get("type")
    if kind == "ball":
        return Ball(data["center"], data["radius"])  # type: ignore[arg-type]
    if kind == "halfball":
        return HalfBall(data["center"], data["radius"], data["normal"])  # type: ignore[arg-type]
    if kind == "halfspace":
        return HalfSpace(data["normal"], data["offset"])  # type: ignore[arg-type]
    if kind == "union":
        return Union([obstacle_from_dict(m) for m in data["members"]])  # type: ignore[attr-defined]
    if kind == "polytope":
        halfspaces = [(h["normal"], h["offset"]) for h in data["halfspaces"]]  # type: ignore[attr-defined]
        return Polytope(halfspaces, advisory=bool(data.get("advisory", False)))
    if kind == "convex":
        balls = [(b["center"], b["radius"]) for b in data["balls"]]  # type: ignore[attr-defined]
        hs = [(h["normal"], h["offset"]) for h in data["halfspaces"]]  # type: ignore[attr-defined]
        return ConvexObstacle(balls, hs)
    raise InvalidParameterError(
        f"unknown obstacle type {kind!r}; valid types are ball, halfball, halfspace, union, "
        "polytope, convex"
    )
