"""The set a decision is certified against, written down (invariant: a certificate states what
it covers).

For the input ``u`` a decision applies, check point ``k`` (time ``τ_k`` after the decision)
is certified to lie in

.. math:: S_k = \\{c_k(u) + E_k(u) z + ρ_k b : z \\in Z, ‖b‖ \\le 1\\},

``Z`` the product of unit balls of the uncertainty set (``blocks``), ``ρ_k`` the model-error
radius (zero without side information). :class:`CertifiedSet` holds these arrays, the
check points' schedules (to re-integrate the truth under the same inputs) and whether the
model error was bounded. The simulator records one per cycle; the studies side audits it
against the truth (:mod:`robust_myopic.studies.audit`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import FloatArray

__all__ = ["CertifiedSet"]


@dataclass(frozen=True, eq=False)
class CertifiedSet:
    """The certified sets of one decision's check points at its applied input.

    Attributes
    ----------
    u : ndarray, shape (m,)
        The input the sets are evaluated at.
    times : ndarray, shape (P,)
        Check times after the decision (s).
    labels : tuple of str
        ``"path"``, ``"point"`` or ``"tube"`` per check point.
    flown : ndarray of bool, shape (P,)
        The points on the path the next cycle flies (the probe sequence).
    centers : ndarray, shape (P, dim)
        ``c_k(u)``.
    generators : ndarray, shape (P, dim, K)
        ``E_k(u)``.
    blocks : tuple of int
        Sizes of the unit-ball blocks of ``z``.
    model_radius : ndarray, shape (P,)
        ``ρ_k``.
    model_error_bounded : bool
        True if side information bounded the model error (else ``ρ = 0`` and the sets cover
        observation error on an exactly control-affine model only).
    offsets, durations : tuple of ndarray
        Per check spec, the input offsets after the decision and their durations.
    spec : ndarray of int, shape (P,)
        The check spec of every point.
    """

    u: FloatArray
    times: FloatArray
    labels: tuple[str, ...]
    flown: np.ndarray
    centers: FloatArray
    generators: FloatArray
    blocks: tuple[int, ...]
    model_radius: FloatArray
    model_error_bounded: bool
    offsets: tuple[FloatArray, ...]
    durations: tuple[FloatArray, ...]
    spec: np.ndarray

    @property
    def n_points(self) -> int:
        """Number P of check points."""
        return int(self.times.size)

    def summary(self) -> dict[str, object]:
        """JSON-ready counts (the arrays go to the record's NPZ)."""
        flown = self.model_radius[self.flown]
        return {
            "points": self.n_points, "flown_points": int(self.flown.sum()),
            "blocks": list(self.blocks), "model_error_bounded": self.model_error_bounded,
            "model_radius_max": float(self.model_radius.max()) if self.n_points else 0.0,
            "model_radius_flown_max": float(flown.max()) if flown.size else 0.0,
        }
