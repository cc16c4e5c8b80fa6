"""Unions of obstacles and the rebuilding of an obstacle from its description."""

from __future__ import annotations

from collections.abc import Sequence

from ..errors import DimensionError, InvalidParameterError
from .convex import ConvexObstacle, Obstacle

__all__ = ["Union"]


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
