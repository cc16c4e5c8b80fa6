"""The obstacle interface: a union of convex pieces (see :mod:`robust_myopic.obstacles`)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray

if TYPE_CHECKING:
    from .convex import ConvexObstacle

__all__ = ["Obstacle"]


class Obstacle(ABC):
    """A closed obstacle set in position space (abstract)."""

    @property
    @abstractmethod
    def pieces(self) -> tuple[ConvexObstacle, ...]:
        """The convex pieces whose union is the obstacle."""

    @property
    def dim(self) -> int:
        """Dimension of the position space."""
        return self.pieces[0].dim

    def signed_distance(self, points: ArrayLike) -> FloatArray:
        """Signed Euclidean distance to the set: positive outside, negative inside."""
        p = np.asarray(points, dtype=float)
        return np.min(np.stack([piece.signed_distance(p) for piece in self.pieces]), axis=0)

    def contains(self, points: ArrayLike, inflate: float | FloatArray = 0.0) -> FloatArray:
        """Boolean array: is each point within distance ``inflate`` of the obstacle.

        ``inflate`` (broadcast against the points) is a true Minkowski
        inflation: a point is inside iff its signed distance is ``<= inflate``.
        """
        p = np.asarray(points, dtype=float)
        return np.any(np.stack([piece.contains(p, inflate) for piece in self.pieces]), axis=0)

    def segment_distance(self, start: ArrayLike, end: ArrayLike) -> FloatArray:
        """Minimum signed distance over each segment ``start[i] -> end[i]`` (exact)."""
        a = np.asarray(start, dtype=float)
        b = np.asarray(end, dtype=float)
        return np.min(np.stack([piece.segment_distance(a, b) for piece in self.pieces]), axis=0)

    @abstractmethod
    def to_dict(self) -> dict[str, object]:
        """JSON-ready description (round-trips through :func:`obstacle_from_dict`)."""
