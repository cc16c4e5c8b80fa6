"""Unions of obstacles and the rebuilding of an obstacle from its description."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .._validate import as_vector, positive_float, positive_int
from ..errors import DimensionError, InvalidParameterError
from ..geometry import unit_vector
from .base import Obstacle
from .convex import Ball, ConvexObstacle, HalfBall, HalfSpace

__all__ = ["Union", "obstacle_from_dict", "ring_of_balls"]


class Union(Obstacle):
    """Union of obstacles (flattened into convex pieces)."""

    def __init__(self, members: Sequence[Obstacle]) -> None:
        if not members:
            raise InvalidParameterError("a Union of obstacles needs at least one member")
        pieces: list[ConvexObstacle] = []
        for member in members:
            if not isinstance(member, Obstacle):
                raise InvalidParameterError(
                    f"Union members must be obstacles, got {type(member).__name__}"
                )
            pieces.extend(member.pieces)
        if len({p.dim for p in pieces}) != 1:
            raise DimensionError("all members of a Union must have the same dimension")
        self._members = tuple(members)
        self._pieces = tuple(pieces)

    @property
    def pieces(self) -> tuple[ConvexObstacle, ...]:
        """The convex pieces of all members."""
        return self._pieces

    @property
    def members(self) -> tuple[Obstacle, ...]:
        """The members as given."""
        return self._members

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "union", "members": [m.to_dict() for m in self._members]}


def ring_of_balls(center: ArrayLike, normal: ArrayLike, distance: float, radius: float,
                  count: int) -> Union:
    """``count`` balls of ``radius`` centred on the circle of ``distance`` about ``center`` in
    the plane orthogonal to ``normal`` (an approach guard: seen as an obstacle, it keeps every
    consistent path out of the ring, so arrivals near ``center`` come down through the corridor
    of radius ``distance - radius`` about the normal).
    """
    c = as_vector(center, "center")
    n = unit_vector(normal, "normal")
    if n.size != c.size or c.size != 3:
        raise DimensionError(f"ring_of_balls needs 3-D center and normal, got {c.size}, {n.size}")
    d = positive_float(distance, "distance")
    r = positive_float(radius, "radius")
    k = positive_int(count, "count", minimum=3)
    if r >= d:
        raise InvalidParameterError(
            f"radius ({r}) must be below distance ({d}) to leave a corridor about the axis")
    spare = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = spare - (spare @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    angles = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False)
    return Union([Ball(c + d * (np.cos(a) * e1 + np.sin(a) * e2), r) for a in angles])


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
        from .polytope import Polytope

        halfspaces = [(h["normal"], h["offset"]) for h in data["halfspaces"]]  # type: ignore[attr-defined]
        return Polytope(halfspaces, advisory=bool(data.get("advisory", False)))
    if kind == "convex":
        balls = [(b["center"], b["radius"]) for b in data["balls"]]  # type: ignore[attr-defined]
        hs = [(h["normal"], h["offset"]) for h in data["halfspaces"]]  # type: ignore[attr-defined]
        return ConvexObstacle(balls, hs)
    raise InvalidParameterError(
        f"unknown obstacle type {kind!r}; valid types are ball, halfball, halfspace, union, convex"
    )
