"""``ellipsoid-socp``: Frobenius-norm bound of the target term (``formulations/ellipsoid-socp.md``).

Over a product of unit balls, ``max ‖a + Σ_b B_b z_b‖ <= ‖a‖ + Σ_b ‖B_b‖_2
<= ‖a‖ + Σ_b ‖B_b‖_F``. The spectral norm would need an SDP; the Frobenius
norm is one second-order cone per block. For interval blocks (boxes) it is the
box-socp bound.
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np

from ..._validate import FloatArray
from .common import ConicFormulation, TargetBlock

__all__ = ["EllipsoidSOCP"]


class EllipsoidSOCP(ConicFormulation):
    """Epigraph SOCP with ``q >= ‖a‖ + Σ_blocks ‖B_block‖_F``; objective ``-w q²``."""

    name = "ellipsoid-socp"

    def target_bound(
        self, block: TargetBlock, u: cp.Variable, blocks: tuple[int, ...]
    ) -> tuple[Any, list[Any], dict[str, Any]]:
        """``square(‖a(u)‖ + Σ_blocks ‖B_block(u)‖_F)``."""
        if block.K == 0:
            return cp.sum_squares(block.a(u)), [], {}
        cols = block.columns(u)
        if all(b == 1 for b in blocks):
            spread = cp.sum(cp.norm(cols, 2, axis=1))
        else:
            parts = []
            start = 0
            for size in blocks:
                parts.append(cp.norm(cp.vec(cols[start : start + size, :], order="C"), 2))
                start += size
            spread = sum(parts[1:], parts[0])
        return cp.square(cp.norm(block.a(u), 2) + spread), [], {}

    def certify_target(
        self, a: FloatArray, B: FloatArray, blocks: tuple[int, ...], extra: dict[str, Any]
    ) -> float:
        """``(‖a‖ + Σ_blocks ‖B_block‖_F)²``."""
        total = float(np.linalg.norm(a))
        start = 0
        for size in blocks:
            total += float(np.linalg.norm(B[:, start : start + size]))
            start += size
        return total**2
