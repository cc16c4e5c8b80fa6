"""``box-socp``: triangle-inequality bound of the target term (see ``formulations/box-socp.md``).

``max_z ‖a(u) + B(u) z‖ <= ‖a(u)‖ + Σ_j ‖B_j(u)‖`` over the box ``|z_j| <= 1`` (and
over any ball block, which lies inside its box). Conservative unless the
columns are aligned with ``a``; every term is a second-order cone in ``u``.
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp

from ..._validate import FloatArray
from ..registry import register_formulation
from .base import ConicFormulation
from .parameters import TargetBlock, block_frobenius, triangle_bound

__all__ = ["BoxSOCP"]


class BoxSOCP(ConicFormulation):
    """Epigraph SOCP with the triangle bound ``q >= ‖a‖ + Σ_j ‖B_j‖``; objective ``-w q²``."""

    name = "box-socp"

    def target_bound(
        self, block: TargetBlock, u: cp.Variable, blocks: tuple[int, ...]
    ) -> tuple[Any, list[Any], dict[str, Any]]:
        """``square(‖a(u)‖ + Σ_j ‖column_j(u)‖)``."""
        spread = block_frobenius(block.columns(u), (1,) * block.K)
        return cp.square(cp.norm(block.a(u), 2) + spread), [], {}

    def certify_target(
        self, a: FloatArray, B: FloatArray, blocks: tuple[int, ...], extra: dict[str, Any]
    ) -> float:
        """``(‖a‖ + Σ_j ‖B_j‖)²``."""
        return triangle_bound(a, B)


register_formulation(BoxSOCP.name, BoxSOCP, tags=("conic", "socp"))
