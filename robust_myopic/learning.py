"""Learning the local dynamics from one probing cycle (paper eq. "definethisdantong").

From observations ``y_0 … y_{m+1}`` taken every ``eps`` seconds while the probe
inputs ``w_j = u* + Δu^j`` were applied, the learned derivative is

.. math:: v(u) = \\sum_j λ_j(u) (y_{j+1} - y_j) / ε,

with weights fixed by ``Σ λ_j = 1`` and ``Σ λ_j w_j = u``. The weights are affine
in ``u``: ``λ(u) = λ0 + Λ u``, hence ``v(u) = v0 + V u``. For a system with
constant ``f`` and ``g`` the learned derivative is exact.

Perturbations of the observations enter linearly: if the true states are
``y_k + d_k`` then ``v`` gains ``Σ_k c_k(u) d_k`` with sample weights
``c(u) = λ(u)^T Δ / ε`` (``Δ`` the first-difference matrix), also affine in ``u``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._validate import FloatArray, as_matrix, as_vector, positive_float
from .errors import DimensionError
from .probing import ProbeDesign

__all__ = ["LearnedModel", "affine_weights", "difference_matrix", "learn", "unmoved"]


def difference_matrix(n_probes: int) -> FloatArray:
    """The ``(n_probes, n_probes + 1)`` first-difference matrix (``-1`` then ``+1``)."""
    delta = np.zeros((n_probes, n_probes + 1))
    idx = np.arange(n_probes)
    delta[idx, idx] = -1.0
    delta[idx, idx + 1] = 1.0
    return delta


@dataclass(frozen=True, eq=False)
class LearnedModel:
    """The affine model learned in one cycle.

    Attributes
    ----------
    observations : ndarray, shape (m + 2, n)
        ``y_0 … y_{m+1}``.
    probe_inputs : ndarray, shape (m + 1, m)
        The inputs ``w_j`` that were applied.
    eps : float
        Observation interval.
    lambda0, Lambda : ndarray, shapes (m + 1,), (m + 1, m)
        ``λ(u) = lambda0 + Lambda @ u``.
    quotients : ndarray, shape (n, m + 1)
        Column ``j`` is ``(y_{j+1} - y_j) / eps``.
    v0, V : ndarray, shapes (n,), (n, m)
        ``v(u) = v0 + V @ u``.
    """

    observations: FloatArray
    probe_inputs: FloatArray
    eps: float
    lambda0: FloatArray
    Lambda: FloatArray
    quotients: FloatArray
    v0: FloatArray
    V: FloatArray

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return int(self.observations.shape[1])

    @property
    def n_inputs(self) -> int:
        """Input dimension m."""
        return int(self.probe_inputs.shape[1])

    @property
    def latest(self) -> FloatArray:
        """The latest observation ``y_{m+1}``."""
        return self.observations[-1]

    def weights(self, u: ArrayLike) -> FloatArray:
        """``λ(u)``; ``u`` of shape ``(m,)`` or ``(k, m)``."""
        uu = np.asarray(u, dtype=float)
        return self.lambda0 + uu @ self.Lambda.T

    def derivative(self, u: ArrayLike) -> FloatArray:
        """The learned derivative ``v(u)``; ``u`` of shape ``(m,)`` or ``(k, m)``."""
        uu = np.asarray(u, dtype=float)
        return self.v0 + uu @ self.V.T

    def sample_weights(self) -> tuple[FloatArray, FloatArray]:
        """Affine map of the perturbation weights: ``c(u) = c0 + C @ u``, shape ``(m + 2,)``.

        The learned derivative under perturbed states ``y_k + d_k`` is
        ``v(u) + Σ_k c_k(u) d_k``.
        """
        delta = difference_matrix(self.probe_inputs.shape[0])
        return delta.T @ self.lambda0 / self.eps, delta.T @ self.Lambda / self.eps


def affine_weights(probe_inputs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(λ0, Λ)`` with ``λ(u) = λ0 + Λ u``: ``Σ λ_j = 1`` and ``Σ λ_j w_j = u``.

    Solved about the mean probe input, so the conditioning does not depend on
    where the probes sit in the input space.
    """
    W = np.asarray(probe_inputs, dtype=float)
    m = W.shape[1]
    base = W.mean(axis=0)
    Minv = np.linalg.inv(np.vstack([np.ones(m + 1), (W - base).T]))
    Lambda = Minv[:, 1:]
    return Minv[:, 0] - Lambda @ base, Lambda


def learn(
    observations: ArrayLike, probe_inputs: ArrayLike, eps: float, probes: ProbeDesign | None = None
) -> LearnedModel:
    """Learn the affine local model from one probing cycle.

    Parameters
    ----------
    observations : array_like, shape (m + 2, n)
        Observed states ``y_0 … y_{m+1}`` at times ``t0 + j eps``.
    probe_inputs : array_like, shape (m + 1, m)
        Inputs ``w_j`` applied on ``[t0 + j eps, t0 + (j + 1) eps]``.
    eps : float
        Observation interval (> 0).
    probes : ProbeDesign, optional
        If given, used only to check the inputs are affinely independent with
        the design's condition limit; otherwise they are checked directly.

    Returns
    -------
    LearnedModel

    Raises
    ------
    DimensionError, NonFiniteError, InvalidParameterError, IllConditionedProbesError
    """
    W = as_matrix(probe_inputs, "probe_inputs")
    m = W.shape[1]
    if W.shape[0] != m + 1:
        raise DimensionError(
            f"probe_inputs must have shape (m + 1, m) = ({m + 1}, {m}), got {W.shape}"
        )
    Y = as_matrix(observations, "observations")
    if Y.shape[0] != m + 2:
        raise DimensionError(
            f"observations must hold m + 2 = {m + 2} states y_0 … y_(m+1) for m = {m} inputs, "
            f"got {Y.shape[0]}"
        )
    eps = positive_float(eps, "eps")
    design = probes if probes is not None else ProbeDesign(W - W.mean(axis=0))
    if design.n_inputs != m:
        raise DimensionError(f"probes have {design.n_inputs} inputs, probe_inputs have {m}")
    lambda0, Lambda = affine_weights(W)
    quotients = (np.diff(Y, axis=0) / eps).T
    v0 = quotients @ lambda0
    V = quotients @ Lambda
    as_vector(v0, "learned derivative")
    return LearnedModel(
        observations=Y,
        probe_inputs=W,
        eps=eps,
        lambda0=lambda0,
        Lambda=Lambda,
        quotients=quotients,
        v0=v0,
        V=V,
    )


def unmoved(model: LearnedModel, rows: Sequence[int], rtol: float = 1e-9
            ) -> tuple[list[int], list[int]]:
    """The rows of ``rows`` that no input moves and the inputs that move none of them.

    A gain entry counts as zero when ``|V_ik| <= rtol · max |V[rows]|`` (structurally zero at
    this cycle, not a noise effect: a noisy cycle's gain is not zero). Returns
    ``(rows moved by no input, inputs moving no row)``, both as state / input indices.
    """
    V = np.abs(np.asarray(model.V, dtype=float)[list(rows)])
    zero = V <= rtol * (float(V.max()) if V.size else 0.0)
    return ([int(rows[int(i)]) for i in np.flatnonzero(zero.all(axis=1))],
            [int(k) for k in np.flatnonzero(zero.all(axis=0))])

