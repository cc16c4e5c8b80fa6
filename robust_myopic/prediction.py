"""Predicting positions from the learned model: p(u, d) = c(u) + E(u) d.

A predictor maps the latest state ``x`` and a schedule of learned derivatives
(piecewise constant inputs ``u + δ_j`` held for ``dur_j``) to a predicted
position at time ``τ`` after the decision:

* **mechanical** (state = position ``r`` and velocity ``w``; paper eq. "pred"):
  ``r(τ) = r + τ w + Σ_j κ_j(τ) a(u + δ_j)``, with ``a`` the velocity rows of
  ``v`` and ``κ_j`` the double integral of the indicator of segment ``j``. For a
  single segment this is ``r + τ w + τ²/2 a(u)``.
* **first-order**: ``x(τ) = x + Σ_j len_j(τ) v(u + δ_j)`` (``x + τ v(u)``).

Both are linear in the state and in the derivative, so with the learned
``v(u) = D λ(u)`` and perturbed states ``y_k + d_k`` the predicted point is

.. math:: p(u, d) = c_0 + C u + (E_0 + \\sum_i u_i E_i) d,

affine in ``u`` for fixed ``d`` and linear in ``d`` for fixed ``u``
(:class:`AffinePoints`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._validate import FloatArray, as_array, positive_float
from .errors import DimensionError, InvalidParameterError
from .learning import LearnedModel, difference_matrix

__all__ = [
    "AffinePoints",
    "FirstOrderPredictor",
    "MechanicalPredictor",
    "Predictor",
    "Schedule",
    "make_predictor",
    "predict_points",
]


@dataclass(frozen=True, eq=False)
class Schedule:
    """Piecewise-constant input offsets ``δ_j`` held for ``durations[j]`` seconds."""

    offsets: FloatArray
    durations: FloatArray

    def __post_init__(self) -> None:
        if self.offsets.ndim != 2 or self.durations.shape != (self.offsets.shape[0],):
            raise DimensionError("Schedule needs offsets (J, m) and durations (J,)")
        if np.any(self.durations <= 0):
            raise InvalidParameterError("Schedule durations must be > 0")

    @classmethod
    def constant(cls, m: int, duration: float) -> Schedule:
        """The base input held for ``duration`` seconds."""
        return cls(np.zeros((1, m)), np.array([positive_float(duration, "duration")]))

    @property
    def starts(self) -> FloatArray:
        """Start time of each segment."""
        return np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])

    @property
    def total(self) -> float:
        """Total duration."""
        return float(self.durations.sum())


def _index_tuple(indices: Sequence[int] | ArrayLike, name: str) -> tuple[int, ...]:
    arr = np.asarray(indices)
    if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise DimensionError(f"{name} must be a non-empty sequence of integer state indices")
    if len(set(arr.tolist())) != arr.size or np.any(arr < 0):
        raise DimensionError(f"{name} must hold distinct non-negative indices, got {arr.tolist()}")
    return tuple(int(i) for i in arr)


class Predictor(ABC):
    """Maps the learned model to predicted positions (abstract)."""

    #: Registry name (``"mechanical"`` or ``"first-order"``).
    name: str
    #: State indices of the predicted position (dimension ``dim``).
    position: tuple[int, ...]

    @property
    def dim(self) -> int:
        """Dimension of the predicted position."""
        return len(self.position)

    @property
    def driven(self) -> tuple[int, ...]:
        """The state rows whose learned derivative the input must move (the first-order
        predictor's positions; the mechanical one's velocities)."""
        return self.position

    def _selector(self, indices: tuple[int, ...], n: int) -> FloatArray:
        if max(indices) >= n:
            raise DimensionError(
                f"{self.name} predictor uses state index {max(indices)} but the state has "
                f"dimension {n}"
            )
        sel = np.zeros((len(indices), n))
        sel[np.arange(len(indices)), indices] = 1.0
        return sel

    @abstractmethod
    def gains(self, n: int, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``H0(τ)`` of shape ``(P, dim, n)`` and ``H1`` of shape ``(dim, n)``."""

    @abstractmethod
    def segment_weights(self, schedule: Schedule, times: FloatArray) -> FloatArray:
        """``h_j(τ)``, shape ``(P, J)``: the weight of segment j's derivative at time τ."""

    @abstractmethod
    def error_radius(self, times: FloatArray, bound: float) -> FloatArray:
        """Radius of the prediction-error tube at ``times`` for a derivative error ``bound``."""

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"name": self.name, "position": list(self.position)}


class MechanicalPredictor(Predictor):
    """``r + τ w + ½ τ² a(u)``: position rows ``position``, velocity rows ``velocity``."""

    @property
    def driven(self) -> tuple[int, ...]:
        """The velocity rows (the input drives the acceleration)."""
        return self.velocity

    name = "mechanical"

    def __init__(self, position: Sequence[int], velocity: Sequence[int]) -> None:
        self.position = _index_tuple(position, "position")
        self.velocity = _index_tuple(velocity, "velocity")
        if len(self.velocity) != len(self.position):
            raise DimensionError("position and velocity index lists must have the same length")
        if set(self.position) & set(self.velocity):
            raise DimensionError("position and velocity indices must not overlap")

    def gains(self, n: int, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``H0(τ) = P_r + τ P_w`` and ``H1 = P_w``."""
        pr = self._selector(self.position, n)
        pw = self._selector(self.velocity, n)
        return pr[None] + times[:, None, None] * pw[None], pw

    def segment_weights(self, schedule: Schedule, times: FloatArray) -> FloatArray:
        """``κ_j(τ) = ½ x² + dur_j · max(τ - t_j - dur_j, 0)``, ``x = clip(τ - t_j, 0, dur_j)``."""
        rel = times[:, None] - schedule.starts[None, :]
        dur = schedule.durations[None, :]
        inside = np.clip(rel, 0.0, dur)
        return 0.5 * inside**2 + dur * np.maximum(rel - dur, 0.0)

    def error_radius(self, times: FloatArray, bound: float) -> FloatArray:
        """``½ bound τ²`` (an acceleration error ``bound`` integrated twice)."""
        return 0.5 * bound * times**2

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {**super().to_dict(), "velocity": list(self.velocity)}


class FirstOrderPredictor(Predictor):
    """``x + τ v(u)`` restricted to the rows ``position``."""

    name = "first-order"

    def __init__(self, position: Sequence[int]) -> None:
        self.position = _index_tuple(position, "position")

    def gains(self, n: int, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``H0 = H1 = P_r``."""
        pr = self._selector(self.position, n)
        return np.broadcast_to(pr, (times.size, *pr.shape)).copy(), pr

    def segment_weights(self, schedule: Schedule, times: FloatArray) -> FloatArray:
        """``len_j(τ) = clip(τ - t_j, 0, dur_j)``."""
        rel = times[:, None] - schedule.starts[None, :]
        return np.clip(rel, 0.0, schedule.durations[None, :])

    def error_radius(self, times: FloatArray, bound: float) -> FloatArray:
        """``bound τ`` (a velocity error ``bound`` integrated once)."""
        return bound * times


def make_predictor(
    name: str, position: Sequence[int], velocity: Sequence[int] | None = None
) -> Predictor:
    """Build a predictor by name (``"mechanical"`` or ``"first-order"``)."""
    if name == "mechanical":
        if velocity is None:
            raise InvalidParameterError("the mechanical predictor needs velocity indices")
        return MechanicalPredictor(position, velocity)
    if name == "first-order":
        return FirstOrderPredictor(position)
    raise InvalidParameterError(
        f"unknown predictor {name!r}; valid predictors are ['first-order', 'mechanical']"
    )


@dataclass(frozen=True, eq=False)
class AffinePoints:
    """Predicted points ``p_k(u, z) = c0_k + C_k u + (E0_k + Σ_i u_i E1_k[..., i]) z``.

    ``z`` is the vector of uncertain scalars (K of them): before a generator is
    applied it is the stacked state perturbation ``d`` (``n (m + 2)`` scalars,
    sample-major); after :meth:`with_generator` it is the normalised variable
    of an uncertainty set.

    Attributes
    ----------
    times : ndarray, shape (P,)
        Look-ahead time of each point.
    c0 : ndarray, shape (P, dim)
    C : ndarray, shape (P, dim, m)
    E0 : ndarray, shape (P, dim, K)
    E1 : ndarray, shape (P, dim, K, m)
    """

    times: FloatArray
    c0: FloatArray
    C: FloatArray
    E0: FloatArray
    E1: FloatArray

    @property
    def n_points(self) -> int:
        """Number P of points."""
        return int(self.c0.shape[0])

    @property
    def dim(self) -> int:
        """Dimension of a point."""
        return int(self.c0.shape[1])

    @property
    def n_uncertain(self) -> int:
        """Number K of uncertain scalars."""
        return int(self.E0.shape[2])

    def center(self, u: ArrayLike) -> FloatArray:
        """``c(u)``: shape ``(..., P, dim)`` for ``u`` of shape ``(..., m)``."""
        uu = np.asarray(u, dtype=float)
        return self.c0 + np.einsum("pdm,...m->...pd", self.C, uu)

    def generators(self, u: ArrayLike) -> FloatArray:
        """``E(u)``: shape ``(..., P, dim, K)``."""
        uu = np.asarray(u, dtype=float)
        return self.E0 + np.einsum("pdkm,...m->...pdk", self.E1, uu)

    def points(self, u: ArrayLike, z: ArrayLike) -> FloatArray:
        """``p(u, z)`` for ``u`` ``(N, m)`` and ``z`` ``(V, K)``: shape ``(N, P, V, dim)``."""
        zz = np.asarray(z, dtype=float)
        c = self.center(u)
        E = self.generators(u)
        return c[..., None, :] + np.einsum("npdk,vk->npvd", E, zz)

    def with_generator(self, T: FloatArray) -> AffinePoints:
        """Substitute ``d = T z`` (T of shape ``(K_old, K_new)``)."""
        return AffinePoints(
            times=self.times,
            c0=self.c0,
            C=self.C,
            E0=np.einsum("pdk,kj->pdj", self.E0, T),
            E1=np.einsum("pdkm,kj->pdjm", self.E1, T),
        )

    def mapped(self, M: FloatArray, origin: FloatArray) -> AffinePoints:
        """The points ``origin + M (p - origin)`` (``M`` of shape ``(dim, dim)``)."""
        return AffinePoints(
            times=self.times,
            c0=origin + (self.c0 - origin) @ M.T,
            C=np.einsum("ed,pdm->pem", M, self.C),
            E0=np.einsum("ed,pdk->pek", M, self.E0),
            E1=np.einsum("ed,pdkm->pekm", M, self.E1),
        )

    def take(self, index: ArrayLike) -> AffinePoints:
        """The subset of points ``index``."""
        idx = np.asarray(index, dtype=int)
        return AffinePoints(self.times[idx], self.c0[idx], self.C[idx], self.E0[idx], self.E1[idx])

    @staticmethod
    def concatenate(parts: Sequence[AffinePoints]) -> AffinePoints:
        """Stack several point sets (same m, dim and K)."""
        return AffinePoints(
            times=np.concatenate([p.times for p in parts]),
            c0=np.concatenate([p.c0 for p in parts]),
            C=np.concatenate([p.C for p in parts]),
            E0=np.concatenate([p.E0 for p in parts]),
            E1=np.concatenate([p.E1 for p in parts]),
        )


def predict_points(
    model: LearnedModel, predictor: Predictor, schedule: Schedule, times: ArrayLike
) -> AffinePoints:
    """Affine prediction of the positions at ``times`` under ``schedule``.

    Parameters
    ----------
    model : LearnedModel
        The learned local model (its latest observation is the initial state).
    predictor : Predictor
    schedule : Schedule
        Input offsets relative to the decision ``u`` and their durations.
    times : array_like, shape (P,)
        Times after the decision.

    Returns
    -------
    AffinePoints
        With ``K = n (m + 2)`` uncertain scalars: the stacked perturbations
        ``d_0 … d_{m+1}`` of the observations (sample-major).
    """
    tau = as_array(times, "times").reshape(-1)
    if np.any(tau < 0):
        raise InvalidParameterError("prediction times must be >= 0")
    n, m = model.n_states, model.n_inputs
    if schedule.offsets.shape[1] != m:
        raise DimensionError(f"schedule offsets have {schedule.offsets.shape[1]} inputs, not {m}")
    H0, H1 = predictor.gains(n, tau)
    h = predictor.segment_weights(schedule, tau)  # (P, J)
    hsum = h.sum(axis=1)  # (P,)
    lam_seg = model.lambda0[None, :] + schedule.offsets @ model.Lambda.T  # (J, m+1)
    ell0 = h @ lam_seg  # (P, m+1)
    D = model.quotients  # (n, m+1)
    H1D = H1 @ D  # (dim, m+1)
    c0 = np.einsum("pdn,n->pd", H0, model.latest) + ell0 @ H1D.T
    C = hsum[:, None, None] * (H1 @ model.V)[None]
    # perturbation weights per sample k: gamma(u) = Δ^T ell(u) / eps
    n_samples = m + 2
    delta = difference_matrix(m + 1)
    gamma0 = ell0 @ delta / model.eps  # (P, m+2)
    gamma1 = hsum[:, None, None] * (delta.T @ model.Lambda)[None] / model.eps  # (P, m+2, m)
    dim = predictor.dim
    E0 = np.einsum("pk,dn->pdkn", gamma0, H1)
    E0[:, :, -1, :] += H0
    E1 = np.einsum("pkm,dn->pdknm", gamma1, H1)
    P = tau.size
    return AffinePoints(
        times=tau,
        c0=c0,
        C=C,
        E0=E0.reshape(P, dim, n_samples * n),
        E1=E1.reshape(P, dim, n_samples * n, m),
    )
