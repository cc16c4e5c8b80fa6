"""Uncertainty sets of the probe states: the true states consistent with observations.

With observations ``y_0 … y_{m+1}`` the true states are ``y_k + d_k``. A set
describes the admissible perturbations ``d = (d_0, …, d_{m+1})`` (stacked
sample-major, ``n (m + 2)`` scalars). Every set is represented by a generator:
``d = T z`` with ``z`` in a product of unit balls of sizes ``blocks``
(a block of size 1 is an interval ``|z_k| <= 1``, so boxes are products of
1-D balls). ``K = sum(blocks)`` is the number of uncertain scalars.

* :class:`Box` — per-component radii, independent per sample (zero radius: the
  component is known exactly).
* :class:`Ellipsoid` — ``d_k = P_k z_k``, ``‖z_k‖ <= 1``, one shape matrix per
  sample (PSD checked). :meth:`Ellipsoid.ball` is the paper's
  ``‖x_true - x_obs‖ <= Δ``.
* :class:`Bias` — one constant offset shared by all samples, inside a box.
  Differences of samples cancel, so the learned derivative is unaffected.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._validate import FloatArray, as_array, positive_float, positive_int
from .errors import DimensionError, InvalidParameterError, NonFiniteError

__all__ = [
    "Bias",
    "Box",
    "Ellipsoid",
    "Generator",
    "UncertaintySet",
    "block_slices",
    "support",
    "support_frobenius",
    "worst_direction",
]


def block_slices(blocks: Sequence[int]) -> list[slice]:
    """Slices of ``z`` for each unit-ball block of sizes ``blocks``."""
    edges = np.concatenate([[0], np.cumsum(blocks)]).astype(int)
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def support(w: FloatArray, slices: list[slice]) -> FloatArray:
    """Support function of the unit-ball product at ``w`` (last axis = z)."""
    if not slices:
        return np.zeros(w.shape[:-1])
    return np.sum(np.stack([np.linalg.norm(w[..., s], axis=-1) for s in slices]), axis=0)


def worst_direction(w: FloatArray, slices: list[slice]) -> FloatArray:
    """``argmax_z w·z`` over the unit-ball product (last axis = z)."""
    z = np.zeros_like(w)
    for s in slices:
        norm = np.linalg.norm(w[..., s], axis=-1, keepdims=True)
        z[..., s] = np.where(norm > 0, w[..., s] / np.where(norm > 0, norm, 1.0), 0.0)
    return z


def support_frobenius(E: FloatArray, slices: list[slice]) -> FloatArray:
    """``Σ_blocks ‖E_block‖_F`` over the last two axes (an upper bound of ``max_z ‖E z‖``)."""
    if not slices:
        return np.zeros(E.shape[:-2])
    return np.sum(
        np.stack([np.sqrt(np.einsum("...dk,...dk->...", E[..., s], E[..., s])) for s in slices]),
        axis=0,
    )



@dataclass(frozen=True, eq=False)
class Generator:
    """``d = T z`` with ``z`` in the product of unit balls of sizes ``blocks``."""

    T: FloatArray
    blocks: tuple[int, ...]

    @property
    def n_uncertain(self) -> int:
        """K, the number of uncertain scalars."""
        return int(sum(self.blocks))

    @property
    def is_box(self) -> bool:
        """True if every block is an interval (the set is a zonotope/box image)."""
        return all(b == 1 for b in self.blocks)

    def block_slices(self) -> list[slice]:
        """Slices of ``z`` for each block."""
        return block_slices(self.blocks)


def _radii(value: ArrayLike, name: str) -> FloatArray:
    arr = as_array(value, name, finite=False)
    if np.any(np.isnan(arr)) or np.any(np.isinf(arr)):
        raise NonFiniteError(f"{name} must be finite (no NaN/inf), got {arr.tolist()}")
    if np.any(arr < 0):
        raise InvalidParameterError(
            f"{name} must be >= 0 (a radius), got {arr.tolist()}; "
            "use 0 for exactly known components"
        )
    if arr.ndim not in (1, 2) or arr.size == 0:
        raise DimensionError(f"{name} must have shape (n,) or (n_samples, n), got {arr.shape}")
    return arr


class UncertaintySet(ABC):
    """A set of perturbations of the probe states (abstract)."""

    @abstractmethod
    def generator(self, n_states: int, n_samples: int) -> Generator:
        """The generator ``(T, blocks)`` for ``n_samples`` states of dimension ``n_states``."""

    @abstractmethod
    def sample_bounds(self, n_states: int) -> FloatArray:
        """Per-component bound ``|d_k,i| <= b_i`` implied by the set for one sample."""

    @abstractmethod
    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""

    def difference_bounds(self, n_states: int) -> FloatArray:
        """Per-component bound ``|d_(k+1),i - d_k,i| <= b_i`` between consecutive samples
        (twice :meth:`sample_bounds`; zero for a :class:`Bias`, whose samples share one offset)."""
        return 2.0 * self.sample_bounds(n_states)

    def n_uncertain(self, n_states: int, n_samples: int) -> int:
        """K, the number of uncertain scalars."""
        return self.generator(n_states, n_samples).n_uncertain

    def support(self, direction: ArrayLike, n_states: int, n_samples: int) -> float:
        """``max_{d in set} direction · d`` (``direction`` of length ``n_states * n_samples``)."""
        gen = self.generator(n_states, n_samples)
        a = as_array(direction, "direction").reshape(-1)
        if a.size != gen.T.shape[0]:
            raise DimensionError(f"direction must have length {gen.T.shape[0]}, got {a.size}")
        return float(support(gen.T.T @ a, gen.block_slices()))

    def vertices(self, n_states: int, n_samples: int) -> FloatArray:
        """All ``2^K`` vertices ``d`` (rows) of a box-type set.

        Raises
        ------
        InvalidParameterError
            For sets with blocks larger than 1 (they have no vertices).
        """
        gen = self.generator(n_states, n_samples)
        if not gen.is_box:
            raise InvalidParameterError(f"{type(self).__name__} has no vertices (it is curved)")
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=gen.n_uncertain)))
        return signs.reshape(-1, gen.n_uncertain) @ gen.T.T

    def contains(self, perturbation: ArrayLike, tol: float = 1e-9) -> bool:
        """Is the ``(n_samples, n)`` perturbation in the set."""
        d = as_array(perturbation, "perturbation")
        if d.ndim != 2:
            raise DimensionError(f"perturbation must have shape (n_samples, n), got {d.shape}")
        return self._contains(d, tol)

    @abstractmethod
    def _contains(self, d: FloatArray, tol: float) -> bool:
        """Membership test for a validated ``(n_samples, n)`` array."""


class Box(UncertaintySet):
    """Independent per-sample box ``|d_k,i| <= radii[i]`` (or ``radii[k, i]``).

    Parameters
    ----------
    radii : array_like, shape (n,) or (n_samples, n)
        Non-negative radii; zero marks an exactly known component.
    """

    def __init__(self, radii: ArrayLike) -> None:
        self.radii = _radii(radii, "radii")

    def full_radii(self, n_states: int, n_samples: int) -> FloatArray:
        """The radii of every sample, shape ``(n_samples, n_states)``."""
        r = self.radii
        if r.shape[-1] != n_states:
            raise DimensionError(
                f"Box radii have {r.shape[-1]} components but the state has {n_states}"
            )
        if r.ndim == 1:
            return np.broadcast_to(r, (n_samples, n_states))
        if r.shape[0] != n_samples:
            raise DimensionError(
                f"Box radii are given for {r.shape[0]} samples but a cycle has {n_samples}"
            )
        return r

    def generator(self, n_states: int, n_samples: int) -> Generator:
        """Columns ``r_k,i e_(k,i)`` for every non-zero radius."""
        flat = self.full_radii(n_states, n_samples).reshape(-1)
        idx = np.flatnonzero(flat > 0)
        T = np.zeros((flat.size, idx.size))
        T[idx, np.arange(idx.size)] = flat[idx]
        return Generator(T, (1,) * idx.size)

    def sample_bounds(self, n_states: int) -> FloatArray:
        """Largest radius over samples per component."""
        r = self.radii
        if r.shape[-1] != n_states:
            raise DimensionError(
                f"Box radii have {r.shape[-1]} components but the state has {n_states}"
            )
        return r if r.ndim == 1 else r.max(axis=0)

    def _contains(self, d: FloatArray, tol: float) -> bool:
        return bool(np.all(np.abs(d) <= self.full_radii(d.shape[1], d.shape[0]) + tol))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "box", "radii": self.radii.tolist()}


class Bias(UncertaintySet):
    """One constant offset ``b`` shared by every sample, ``|b_i| <= radii[i]``.

    Parameters
    ----------
    radii : array_like, shape (n,)
        Non-negative radii of the common offset.
    """

    def __init__(self, radii: ArrayLike) -> None:
        self.radii = _radii(radii, "radii")
        if self.radii.ndim != 1:
            raise DimensionError(f"Bias radii must have shape (n,), got {self.radii.shape}")

    def generator(self, n_states: int, n_samples: int) -> Generator:
        """Column ``i`` is ``radii[i]`` on component ``i`` of every sample."""
        if self.radii.size != n_states:
            raise DimensionError(
                f"Bias radii have {self.radii.size} components but the state has {n_states}"
            )
        idx = np.flatnonzero(self.radii > 0)
        T = np.zeros((n_samples * n_states, idx.size))
        for col, i in enumerate(idx):
            T[i::n_states, col] = self.radii[i]
        return Generator(T, (1,) * idx.size)

    def sample_bounds(self, n_states: int) -> FloatArray:
        """The radii."""
        if self.radii.size != n_states:
            raise DimensionError(
                f"Bias radii have {self.radii.size} components but the state has {n_states}"
            )
        return self.radii

    def difference_bounds(self, n_states: int) -> FloatArray:
        """Zero: consecutive samples share the offset."""
        return np.zeros_like(self.sample_bounds(n_states))

    def _contains(self, d: FloatArray, tol: float) -> bool:
        same = bool(np.all(np.abs(d - d[0]) <= tol))
        return same and bool(np.all(np.abs(d[0]) <= self.sample_bounds(d.shape[1]) + tol))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "bias", "radii": self.radii.tolist()}


class Ellipsoid(UncertaintySet):
    """Per-sample ellipsoids ``d_k = P_k z_k``, ``‖z_k‖ <= 1``.

    Parameters
    ----------
    shape : array_like, shape (n, n) or (n_samples, n, n)
        Symmetric positive semidefinite shape matrices ``P_k`` (singular
        allowed: components outside the range are known exactly).
    """

    def __init__(self, shape: ArrayLike) -> None:
        P = as_array(shape, "shape")
        if P.ndim == 2:
            P = P[None]
        if P.ndim != 3 or P.shape[1] != P.shape[2] or P.shape[1] == 0:
            raise DimensionError(
                f"Ellipsoid shape must be (n, n) or (n_samples, n, n), got {np.shape(shape)}"
            )
        if not np.allclose(P, np.swapaxes(P, 1, 2), atol=1e-12 * max(1.0, np.abs(P).max())):
            raise InvalidParameterError("Ellipsoid shape matrix must be symmetric")
        eig = np.linalg.eigvalsh(P)
        if np.any(eig < -1e-10 * max(1.0, float(np.abs(eig).max()))):
            raise InvalidParameterError(
                f"Ellipsoid shape matrix must be positive semidefinite; smallest eigenvalue "
                f"{float(eig.min()):.3g} (use P = L @ L.T or a diagonal of radii)"
            )
        self.shape = P
        self._per_sample = np.asarray(shape).ndim == 3

    @classmethod
    def ball(
        cls, delta: float, n_states: int, components: Sequence[int] | None = None
    ) -> Ellipsoid:
        """The paper's ball ``‖d_k‖ <= delta`` (optionally on some components only)."""
        delta = positive_float(delta, "delta", allow_zero=True)
        n = positive_int(n_states, "n_states")
        diag = np.zeros(n)
        idx = list(range(n)) if components is None else list(components)
        if any(i < 0 or i >= n for i in idx):
            raise DimensionError(f"components must be state indices in [0, {n}), got {idx}")
        diag[idx] = delta
        return cls(np.diag(diag))

    def shape_blocks(self, n_states: int, n_samples: int) -> FloatArray:
        """The shape matrix of every sample, shape ``(n_samples, n, n)``."""
        if self.shape.shape[1] != n_states:
            raise DimensionError(
                f"Ellipsoid shape is {self.shape.shape[1]}-D but the state has {n_states}"
            )
        if self._per_sample:
            if self.shape.shape[0] != n_samples:
                raise DimensionError(
                    f"Ellipsoid has {self.shape.shape[0]} shape matrices but a cycle has "
                    f"{n_samples} samples"
                )
            return self.shape
        return np.broadcast_to(self.shape[0], (n_samples, n_states, n_states))

    def generator(self, n_states: int, n_samples: int) -> Generator:
        """Block ``k`` is ``U_r Σ_r`` (range of ``P_k``), so ``K`` counts only uncertain axes."""
        mats = self.shape_blocks(n_states, n_samples)
        cols: list[FloatArray] = []
        blocks: list[int] = []
        for k, P in enumerate(mats):
            w, U = np.linalg.eigh(P)
            keep = w > 1e-12 * max(1.0, float(w.max(initial=0.0)))
            if not np.any(keep):
                continue
            block = np.zeros((n_samples * n_states, int(keep.sum())))
            block[k * n_states : (k + 1) * n_states] = U[:, keep] * w[keep]
            cols.append(block)
            blocks.append(int(keep.sum()))
        if not cols:
            return Generator(np.zeros((n_samples * n_states, 0)), ())
        return Generator(np.hstack(cols), tuple(blocks))

    def sample_bounds(self, n_states: int) -> FloatArray:
        """``max_k sqrt(diag(P_k P_k^T))`` per component."""
        mats = self.shape
        if mats.shape[1] != n_states:
            raise DimensionError(
                f"Ellipsoid shape is {mats.shape[1]}-D but the state has {n_states}"
            )
        return np.sqrt(np.einsum("kij,kij->ki", mats, mats)).max(axis=0)

    def _contains(self, d: FloatArray, tol: float) -> bool:
        mats = self.shape_blocks(d.shape[1], d.shape[0])
        for P, dk in zip(mats, d, strict=True):
            z, *_ = np.linalg.lstsq(P, dk, rcond=None)
            if np.linalg.norm(P @ z - dk) > tol * max(1.0, float(np.linalg.norm(dk))) or (
                np.linalg.norm(z) > 1 + tol
            ):
                return False
        return True

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "ellipsoid", "shape": self.shape.tolist(), "per_sample": self._per_sample}

