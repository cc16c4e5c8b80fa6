"""``ellipsoid-socp``: Frobenius-norm bound of the target term (``formulations/ellipsoid-socp.md``).

Over a product of unit balls, ``max ‖a + Σ_b B_b z_b‖ <= ‖a‖ + Σ_b ‖B_b‖_2
<= ‖a‖ + Σ_b ‖B_b‖_F``. The spectral norm would need an SDP; the Frobenius
norm is one second-order cone per block. For interval blocks (boxes) it is the
box-socp bound.
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp

from ..._validate import FloatArray
from ..registry import register_formulation
from .base import ConicFormulation
from .parameters import TargetBlock, block_frobenius, frobenius_bound

__all__ = ["EllipsoidSOCP"]


class EllipsoidSOCP(ConicFormulation):
    """Epigraph SOCP with ``q >= ‖a‖ + Σ_blocks ‖B_block‖_F``; objective ``-w q²``."""

    name = "ellipsoid-socp"

    def target_bound(
        self, block: TargetBlock, u: cp.Variable, blocks: tuple[int, ...]
    ) -> tuple[Any, list[Any], dict[str, Any]]:
        """``square(‖a(u)‖ + Σ_blocks ‖B_block(u)‖_F)``."""
        spread = block_frobenius(block.columns(u), blocks)
        return cp.square(cp.norm(block.a(u), 2) + spread), [], {}

    def certify_target(
        self, a: FloatArray, B: FloatArray, blocks: tuple[int, ...], extra: dict[str, Any]
    ) -> float:
        """``(‖a‖ + Σ_blocks ‖B_block‖_F)²``."""
        return frobenius_bound(a, B, blocks)


register_formulation(EllipsoidSOCP.name, EllipsoidSOCP, tags=("conic", "socp"))
