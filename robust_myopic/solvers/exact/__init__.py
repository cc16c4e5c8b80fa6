"""Exact building blocks of the reference solver.

* :mod:`.screen` — certified vectorised safe/unsafe certificates for many candidates;
* :mod:`.socp` — the exact robust safety test (one SOCP per point and piece);
* :mod:`.separation` — robust separating half-spaces (conic constraints, fallback ranking);
* :mod:`.inner` — the exact inner worst case of the goodness over the uncertainty set.
"""

from .inner import DEFAULT_VERTEX_CAP, InnerMinimizer, InnerResult, max_norm_on_ball
from .screen import (
    AMBIGUOUS,
    SAFE,
    UNSAFE,
    UNSAFE_TOL,
    SafetyScreen,
    constituent_slacks,
    pair_slacks,
    screen,
)
from .separation import robust_halfspaces
from .socp import (
    closest_points,
    exact_clearance,
    exact_piece_clearance,
    min_distance,
    piece_clearance,
)

__all__ = [
    "AMBIGUOUS",
    "DEFAULT_VERTEX_CAP",
    "SAFE",
    "UNSAFE",
    "UNSAFE_TOL",
    "InnerMinimizer",
    "InnerResult",
    "SafetyScreen",
    "closest_points",
    "constituent_slacks",
    "exact_clearance",
    "exact_piece_clearance",
    "max_norm_on_ball",
    "min_distance",
    "pair_slacks",
    "piece_clearance",
    "robust_halfspaces",
    "screen",
]
