"""Unions of obstacles and the rebuilding of an obstacle from its description."""

from __future__ import annotations

from collections.abc import Sequence

from ..errors import DimensionError, InvalidParameterError
from .base import Obstacle
from .convex import Ball, ConvexObstacle, HalfBall, HalfSpace

__all__ = ["Union", "obstacle_from_dict"]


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
    if kind == "convex":
        balls = [(b["center"], b["radius"]) for b in data["balls"]]  # type: ignore[attr-defined]
        hs = [(h["normal"], h["offset"]) for h in data["halfspaces"]]  # type: ignore[attr-defined]
        return ConvexObstacle(balls, hs)
    raise InvalidParameterError(
        f"unknown obstacle type {kind!r}; valid types are ball, halfball, halfspace, union, convex"
    )
