"""Probe designs: the m+1 affinely independent input offsets applied each cycle.

Each cycle applies ``u* + Δu^j`` for ``j = 0..m``, each for ``eps`` seconds. The
offsets are fixed for a controller, so the set of admissible *base* inputs is U
shrunk by the probe offsets (:meth:`ProbeDesign.decision_set`): every probe then
stays inside U whatever base input the controller picks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._validate import FloatArray, as_matrix, positive_float, positive_int
from .errors import DimensionError, IllConditionedProbesError, InvalidParameterError
from .inputs import InputBox

__all__ = ["ProbeDesign"]

#: Default limit on the condition number of the probe-difference matrix.
DEFAULT_MAX_CONDITION = 1e6


@dataclass(frozen=True, eq=False)
class ProbeDesign:
    """Probe offsets ``Δu^0 … Δu^m`` (rows of ``offsets``).

    Parameters
    ----------
    offsets : array_like, shape (m + 1, m)
        Row ``j`` is ``Δu^j``. The rows must be affinely independent.
    max_condition : float, optional
        Largest accepted condition number of the matrix of differences
        ``[Δu^1 - Δu^0, …, Δu^m - Δu^0]`` (scale invariant). Larger values
        raise :class:`~robust_myopic.errors.IllConditionedProbesError`.

    Raises
    ------
    IllConditionedProbesError
        If the offsets are rank deficient or ill-conditioned.
    """

    offsets: FloatArray
    condition_number: float

    def __init__(self, offsets: ArrayLike, max_condition: float = DEFAULT_MAX_CONDITION) -> None:
        arr = as_matrix(offsets, "offsets")
        m = arr.shape[1]
        if arr.shape != (m + 1, m):
            raise DimensionError(
                f"offsets must have shape (m + 1, m) = ({m + 1}, {m}) for m = {m} inputs, "
                f"got {arr.shape}"
            )
        limit = positive_float(max_condition, "max_condition")
        diffs = (arr[1:] - arr[0]).T
        with np.errstate(all="ignore"):
            cond = float(np.linalg.cond(diffs)) if np.any(diffs) else float("inf")
        if not np.isfinite(cond) or cond > limit:
            raise IllConditionedProbesError(
                f"probe offsets are not affinely independent: the condition number of "
                f"[Δu^1 - Δu^0, …, Δu^m - Δu^0] is {cond:.3g} (limit {limit:.3g}); "
                "use m + 1 offsets spanning every input direction, "
                "e.g. ProbeDesign.simplex(m, size)"
            )
        object.__setattr__(self, "offsets", arr)
        object.__setattr__(self, "condition_number", cond)

    @classmethod
    def simplex(cls, m: int, size: float, *, centered: bool = True) -> ProbeDesign:
        """A regular simplex of probe offsets.

        Parameters
        ----------
        m : int
            Number of inputs.
        size : float
            Radius of the simplex (largest ``‖Δu^j‖``).
        centered : bool, optional
            If True (default) the offsets are the vertices of a regular simplex
            centred at zero, so the mean input over a cycle equals the base
            input. If False, ``Δu^0 = 0`` and ``Δu^j = size e_j``.
        """
        m = positive_int(m, "m")
        size = positive_float(size, "size")
        if not centered:
            return cls(np.vstack([np.zeros(m), size * np.eye(m)]))
        vertices = np.eye(m + 1) - 1.0 / (m + 1)
        basis, _ = np.linalg.qr(vertices[:, :m])
        coords = vertices @ basis
        coords *= size / np.max(np.linalg.norm(coords, axis=1))
        return cls(coords)

    @property
    def n_inputs(self) -> int:
        """Number m of inputs."""
        return int(self.offsets.shape[1])

    @property
    def n_probes(self) -> int:
        """Number m + 1 of probe inputs per cycle."""
        return int(self.offsets.shape[0])

    @property
    def size(self) -> float:
        """Largest offset norm ``max_j ‖Δu^j‖`` (the δ of the paper's Theorem 1)."""
        return float(np.max(np.linalg.norm(self.offsets, axis=1)))

    def decision_set(self, input_set: InputBox) -> InputBox:
        """Base inputs ``u`` with every probe ``u + Δu^j`` inside ``input_set``."""
        if input_set.dim != self.n_inputs:
            raise DimensionError(
                f"input set has {input_set.dim} inputs but the probes have {self.n_inputs}"
            )
        return input_set.shrink(
            self.offsets.min(axis=0), self.offsets.max(axis=0), "the probe offsets"
        )

    def inputs(self, base: ArrayLike) -> FloatArray:
        """The probe inputs ``base + Δu^j``, shape ``(m + 1, m)``."""
        b = np.asarray(base, dtype=float)
        if b.shape != (self.n_inputs,):
            raise DimensionError(f"base must have shape ({self.n_inputs},), got {b.shape}")
        return b[None, :] + self.offsets

    def check_inside(self, base: ArrayLike, input_set: InputBox) -> None:
        """Raise :class:`InvalidParameterError` if a probe around ``base`` leaves U."""
        probes = self.inputs(base)
        if not input_set.contains(probes, tol=1e-9):
            raise InvalidParameterError(
                f"probe inputs around base {np.asarray(base).tolist()} leave U = "
                f"[{input_set.lower.tolist()}, {input_set.upper.tolist()}]; choose a base input "
                "inside ProbeDesign.decision_set(U) or smaller probes"
            )
