"""Exact building blocks of the reference solver, and the reference itself.

* :mod:`.sampling` — the exact reference formulation (``"sampling"``; imported by
  :mod:`robust_myopic.solvers`, not here) and :mod:`.grid_fallback`, its elastic fallback on
  the grid;
* :mod:`.screen` — certified vectorised safe/unsafe certificates for many candidates;
* :mod:`.socp` — the exact robust safety test (one SOCP per point and piece);
* :mod:`.halfspaces` — robust half-space rows affine in u and their bounds over the box;
* :mod:`.separation` — robust separating half-spaces (conic constraints, fallback ranking);
* :mod:`.inner` — the exact inner worst case of the goodness over the uncertainty set, and
  :mod:`.box_inner`, its branch and bound over a box;
* :mod:`.touchdown` and :mod:`.touchdown_bound` — each consistent trajectory's own
  touchdown, and a certified bound of every consistent trajectory's touchdown distance.
  They use only the decision problem (what the controller sees), so they are exact
  computations of this room, though today only the validation study calls them.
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
