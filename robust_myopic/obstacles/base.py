"""The obstacle interface (:class:`~robust_myopic.obstacles.convex.Obstacle`, a union of
convex pieces), kept importable from here; it is defined beside its pieces in :mod:`.convex`.
"""

from __future__ import annotations

from .convex import Obstacle

__all__ = ["Obstacle"]
