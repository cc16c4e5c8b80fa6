"""Side information: what the user knows about the plant beyond control-affinity.

The learned model is exact only for a plant ``ẋ = f + G u`` with *constant* ``f`` and
``G``. A real plant's ``f(x)`` and ``G(x)`` change with the state along the probe cycle and
along the predicted path, so the true path leaves the set the observations alone certify
(``formulations/model-error.md``). :class:`SideInformation` states how fast they may change:
block Lipschitz constants in the state,

.. math::

    ‖f_I(x) - f_I(x')‖ \\le \\sum_J L^f_{IJ} ‖x_J - x'_J‖, \\qquad
    ‖(G_I(x) - G_I(x')) u‖ \\le \\sum_J L^G_{IJ} ‖x_J - x'_J‖ \\, ‖u‖,

for a partition of the state indices into blocks ``I, J`` (Euclidean norms inside a
block). One block of every state is the plain Lipschitz constant; one block per component
is the componentwise (matrix) form, tightest where each output depends on few states. From
it :func:`~robust_myopic.model_error.model_error_radius` bounds the learned model's
prediction error, and the controller certifies its hard constraints against the observation
set inflated by that radius.

``side_information=None`` (the default of the controller) keeps the certificate to
observation error on an exactly control-affine model, recorded as
``"model error not bounded"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ._validate import FloatArray, as_array
from .errors import DimensionError, InvalidParameterError, NonFiniteError

__all__ = ["COVERS", "SideInformation"]

#: Which check points the model-error radius inflates: ``"flown"`` — the path the next cycle
#: flies (the probe sequence; the certified part); ``"all"`` — also the look-ahead point, the
#: tube and the continuation (viability heuristics: with the radius of a 24 s continuation a
#: lander may find no admissible input, see ``formulations/model-error.md``).
COVERS = ("flown", "all")


def _lipschitz(value: ArrayLike, name: str, n_blocks: int) -> FloatArray:
    arr = as_array(value, name, finite=False)
    if np.any(np.isnan(arr)) or np.any(np.isinf(arr)):
        raise NonFiniteError(f"{name} must be finite (no NaN/inf), got {arr.tolist()}; "
                             "a plant without a finite Lipschitz constant has no bound")
    if arr.ndim == 0:  # one constant for every pair: implied by ‖f(x) - f(x')‖ <= L ‖x - x'‖
        arr = np.full((n_blocks, n_blocks), float(arr))
    if arr.shape != (n_blocks, n_blocks):
        raise DimensionError(
            f"{name} must be a scalar (one block) or a ({n_blocks}, {n_blocks}) matrix of block "
            f"Lipschitz constants (row: output block, column: state block), got shape "
            f"{arr.shape}")
    if np.any(arr < 0):
        raise InvalidParameterError(f"{name} must be >= 0 (Lipschitz constants), got "
                                    f"{arr.tolist()}")
    return np.array(arr, dtype=float)


class SideInformation:
    """Block Lipschitz constants of the drift ``f`` and the input gain ``G`` in the state.

    Parameters
    ----------
    drift : float or array_like, shape (B, B)
        ``drift[I, J]`` bounds how fast block ``I`` of ``f`` changes with block ``J`` of the
        state (see the module docstring). A scalar ``L`` is the plain Lipschitz constant
        ``‖f(x) - f(x')‖ <= L ‖x - x'‖`` (it bounds every block pair).
    gain : float or array_like, shape (B, B), optional
        The same for ``G`` (operator norm, times ``‖u‖``); default 0 (``G`` constant).
    blocks : sequence of sequences of int, optional
        A partition of the state indices ``0 … n-1`` into blocks. Default: one block of
        every state for a scalar ``drift``, one block per component for a matrix.
    n_states : int, optional
        State dimension; needed when ``blocks`` is not given and ``drift`` is a scalar.
    covers : {"flown", "all"}, optional
        Which check points the radius inflates (:data:`COVERS`, default ``"flown"``).
    source : str, optional
        How the constants were obtained (recorded with every decision).
    rotation : (int, int, int), optional
        ``(i, j, k)``: the derivative of the position pair ``(x_i, x_j)`` is a body-frame
        velocity turned by the heading ``x_k`` (radians, counter-clockwise),
        ``(ẋ_i, ẋ_j) = R(x_k) h(u)`` with ``h`` affine in ``u`` and independent of the state,
        and ``ẋ_k`` is independent of the state (its block's rows of ``drift`` and ``gain``
        are zero). Model memory then identifies ``h`` in the body frame
        (:mod:`robust_myopic.model_rotation`) when a predictor learns both derivatives (for a
        :class:`~robust_myopic.prediction.MechanicalPredictor` name the velocity pair); the
        model-error radius does not use it. Default None.

    Raises
    ------
    InvalidParameterError, NonFiniteError, DimensionError
        A negative or non-finite constant, a matrix whose shape does not match the blocks,
        or blocks that are not a partition of the state.

    Examples
    --------
    The lander in a rotating frame, blocks (position, velocity):

    >>> import numpy as np
    >>> omega, gamma = 4.06e-4, 1e-6
    >>> side = SideInformation([[0.0, 1.0], [omega**2 + gamma, 2 * omega]],
    ...                        blocks=[[0, 1, 2], [3, 4, 5]])
    >>> side.n_states, side.n_blocks
    (6, 2)
    """

    def __init__(
        self,
        drift: float | ArrayLike,
        gain: float | ArrayLike | None = None,
        *,
        blocks: Sequence[Sequence[int]] | None = None,
        n_states: int | None = None,
        covers: Literal["flown", "all"] = "flown",
        source: str = "user",
        rotation: Sequence[int] | None = None,
    ) -> None:
        scalar = np.ndim(drift) == 0
        if blocks is None:
            if scalar:
                if n_states is None:
                    raise InvalidParameterError(
                        "a scalar drift constant needs n_states (or blocks) to know the state")
                blocks = [list(range(int(n_states)))]
            else:
                blocks = [[i] for i in range(int(np.shape(drift)[0]))]
        self.blocks: tuple[tuple[int, ...], ...] = self._partition(blocks, n_states)
        B = len(self.blocks)
        self.drift = _lipschitz(drift, "drift", B)
        self.gain = np.zeros((B, B)) if gain is None else _lipschitz(gain, "gain", B)
        if covers not in COVERS:
            raise InvalidParameterError(f"covers must be one of {list(COVERS)}, got {covers!r}")
        self.covers = covers
        self.source = str(source)
        self.rotation = None if rotation is None else self._rotation(rotation)

    def _rotation(self, rotation: Sequence[int]) -> tuple[int, int, int]:
        try:
            out = tuple(int(v) for v in rotation)
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError(
                f"rotation must be three state indices (i, j, heading), got {rotation!r}"
            ) from exc
        n = self.n_states
        if len(out) != 3 or len(set(out)) != 3 or not all(0 <= v < n for v in out):
            raise InvalidParameterError(
                f"rotation must be three distinct state indices in 0 … {n - 1} (the position "
                f"pair, then the heading), got {list(rotation)}")
        b = int(self.block_of()[out[2]])
        if np.any(self.drift[b]) or np.any(self.gain[b]):
            raise InvalidParameterError(
                f"rotation needs the heading x_{out[2]}'s derivative independent of the state, "
                f"but its block {list(self.blocks[b])} has drift row {self.drift[b].tolist()} "
                f"and gain row {self.gain[b].tolist()}; give the heading its own block with "
                "zero rows")
        return out[0], out[1], out[2]

    @staticmethod
    def _partition(blocks: Sequence[Sequence[int]], n_states: int | None
                   ) -> tuple[tuple[int, ...], ...]:
        try:
            out = tuple(tuple(int(i) for i in b) for b in blocks)
        except (TypeError, ValueError) as exc:
            raise DimensionError(f"blocks must be sequences of state indices, got {blocks!r}"
                                 ) from exc
        flat = sorted(i for b in out for i in b)
        n = len(flat) if n_states is None else int(n_states)
        if any(len(b) == 0 for b in out) or flat != list(range(n)):
            raise DimensionError(
                f"blocks must partition the state indices 0 … {n - 1} (each index in exactly "
                f"one non-empty block), got {[list(b) for b in out]}")
        return out

    @property
    def n_states(self) -> int:
        """State dimension n."""
        return sum(len(b) for b in self.blocks)

    @property
    def n_blocks(self) -> int:
        """Number B of blocks."""
        return len(self.blocks)

    @property
    def is_zero(self) -> bool:
        """True if every constant is zero (``f`` and ``G`` constant: the model is exact)."""
        return not (np.any(self.drift) or np.any(self.gain))

    def block_of(self) -> np.ndarray:
        """Block index of every state component, shape ``(n,)``."""
        out = np.empty(self.n_states, dtype=int)
        for k, b in enumerate(self.blocks):
            out[list(b)] = k
        return out

    def block_norms(self, values: FloatArray) -> FloatArray:
        """Euclidean norm of each block of ``values`` (last axis = state), shape ``(..., B)``."""
        return np.stack([np.linalg.norm(values[..., list(b)], axis=-1) for b in self.blocks],
                        axis=-1)

    def check(self, n_states: int) -> None:
        """Raise :class:`DimensionError` unless the blocks cover a state of ``n_states``."""
        if self.n_states != n_states:
            raise DimensionError(
                f"side information describes a {self.n_states}-state plant but the model has "
                f"{n_states} states; give blocks partitioning 0 … {n_states - 1}")

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"blocks": [list(b) for b in self.blocks], "drift": self.drift.tolist(),
                "gain": self.gain.tolist(), "covers": self.covers, "source": self.source,
                "rotation": None if self.rotation is None else list(self.rotation)}
