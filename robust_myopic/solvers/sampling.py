"""Former location of the exact reference solver, kept so that old imports work.

The solver lives in :mod:`robust_myopic.solvers.exact.sampling` (beside the exact safety
test and inner worst case it is built from); ``from robust_myopic.solvers.sampling import
SamplingSolver`` keeps working until 0.2.
"""

from __future__ import annotations

from .exact.sampling import SamplingSolver

__all__ = ["SamplingSolver"]
