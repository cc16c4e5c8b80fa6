"""``ellipsoid-sdp``: S-lemma bound of the target term (see ``formulations/ellipsoid-sdp.md``).

``t >= ‖a + B z‖²`` for every ``z`` in the product of unit balls (blocks ``b``)
holds if there are multipliers ``μ_b >= 0`` with

    [[t - Σ μ_b,   0,           aᵀ],
     [0,           diag(μ_b I), Bᵀ],
     [a,           B,           I ]]  ⪰ 0,

linear in ``(t, μ, u)`` because ``a`` and ``B`` are affine in ``u``. For one
block (a single ellipsoid, or one interval) this is the S-lemma and *exact*;
with several blocks it is the S-procedure and conservative.
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np

from ..._validate import FloatArray
from ..registry import register_formulation
from .base import ConicFormulation
from .parameters import TargetBlock, triangle_bound

__all__ = ["EllipsoidSDP", "s_procedure_bound"]


def s_procedure_bound(
    a: FloatArray, B: FloatArray, blocks: tuple[int, ...], mu: FloatArray
) -> float:
    """Smallest ``t`` making the LMI hold for the given multipliers (``inf`` if none does).

    With ``N = [[diag(μ), Bᵀ], [B, I]] ≻ 0``, the LMI holds iff
    ``t >= Σ μ + [0; a]ᵀ N⁻¹ [0; a]`` (Schur complement).
    """
    K = B.shape[1]
    d = a.size
    mu = np.maximum(np.asarray(mu, dtype=float), 0.0) + 1e-12
    diag = np.repeat(mu, blocks)
    N = np.zeros((K + d, K + d))
    N[:K, :K] = np.diag(diag)
    N[:K, K:] = B.T
    N[K:, :K] = B
    N[K:, K:] = np.eye(d)
    v = np.concatenate([np.zeros(K), a])
    try:
        L = np.linalg.cholesky(N)
    except np.linalg.LinAlgError:
        return float("inf")
    y = np.linalg.solve(L, v)
    return float(np.sum(mu) + y @ y)


class EllipsoidSDP(ConicFormulation):
    """Epigraph SDP via the S-lemma / S-procedure; objective ``-w t``."""

    name = "ellipsoid-sdp"

    def target_bound(
        self, block: TargetBlock, u: cp.Variable, blocks: tuple[int, ...]
    ) -> tuple[Any, list[Any], dict[str, Any]]:
        """The LMI above, with one multiplier per block."""
        d, K = block.dim, block.K
        t = cp.Variable()
        mu = cp.Variable(len(blocks))  # no attribute: keeps a column in the canonical x
        a = block.a(u)
        B = block.B(u)
        expand = np.repeat(np.eye(len(blocks)), blocks, axis=0)  # (K, n_blocks)
        lmi = cp.bmat([
            [cp.reshape(t - cp.sum(mu), (1, 1), order="C"), np.zeros((1, K)),
             cp.reshape(a, (1, d), order="C")],
            [np.zeros((K, 1)), cp.diag(expand @ mu), B.T],
            [cp.reshape(a, (d, 1), order="C"), B, np.eye(d)],
        ])
        return t, [lmi >> 0, mu >= 0], {"mu": mu, "t": t}

    def certify_target(
        self, a: FloatArray, B: FloatArray, blocks: tuple[int, ...], extra: dict[str, Any]
    ) -> float:
        """Min of two valid upper bounds: the S-procedure at the solver's ``μ`` (any
        ``μ >= 0`` gives one; with one block it is tight up to solver tolerance) and
        the triangle bound. The trust-region maximum is not used: computed
        inexactly it would be *below* the true maximum, i.e. not a certificate."""
        bounds = [triangle_bound(a, B)]
        mu = extra.get("mu")
        if mu is not None:
            for scale in (1.0, 1.0 + 1e-6, 1.0 + 1e-3):
                t = s_procedure_bound(a, B, blocks, np.asarray(mu) * scale)
                if np.isfinite(t):
                    bounds.append(t)
                    break
        return min(bounds)


register_formulation(EllipsoidSDP.name, EllipsoidSDP, tags=("conic", "sdp"))
