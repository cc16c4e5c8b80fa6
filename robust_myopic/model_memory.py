"""Model memory: the local model identified from a window of cycles (set membership).

One cycle's learned derivative divides each sample's error by ``ε``: with position errors of
``r`` the quotient ``(y_(j+1) - y_j) / ε`` is uncertain by ``2r / ε``, and iid noise inflates
the model instead of averaging out. With ``MyopicController(model_window=W)`` the controller
keeps the sample intervals ``[lo_k, hi_k]`` of the last ``W`` cycles (the consistent set of each,
:mod:`robust_myopic.memory`) and, for every learned state component ``i``, finds the set of
local models ``F_i(x̄, w) = a_i + b_i · w`` (affine in the input: the plant is control-affine)
consistent with **all** of them. The true states ``x_k ∈ [lo_k, hi_k]`` of the window satisfy

.. math::

    \\big| x_{k+1,i} - x_{k,i} - ε (a_i + b_i · w_k) \\big| \\le ε\\, η_{k,i},

with ``η_k`` the learning error of interval ``k`` relative to the latest true state ``x̄``
(the smaller of :func:`~robust_myopic.model_error.interval_error_bound`, accumulated along the
window, and :func:`~robust_myopic.model_error.sampled_error_bound`, read from the sample sets,
for the side information; zero without it: exactly constant ``f`` and ``G`` assumed). Linear
programs over ``(a_i, b_i, x_0 … x_N)`` give the exact range of ``F_i(x̄, w_j)`` at each of this
cycle's probe inputs and of ``x̄_i`` itself; noise that differs from sample to sample narrows
them, because every window sample constrains the same ``(a_i, b_i)``.

The ranges are handed to every formulation as *virtual observations* and a
:class:`RateBox`: a generator set whose latest sample is ``x̄ ∈ [x̂ ± r_x]`` and whose quotients
are ``ν_j ∈ [ν̂_j ± r_j]`` — the learned model ``v(u) = Σ_j λ_j(u) ν_j`` then spans exactly the
box of models (``λ`` reproduces affine functions), and nothing in a formulation changes. The
rates bound the true derivative at ``x̄`` directly, so the check points' model-error radius keeps
only its drift part (no learning error). Derivation: ``formulations/memory.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from ._validate import FloatArray, as_array
from .errors import DimensionError
from .model_error import LearningBound, interval_error_bound, sampled_error_bound
from .model_rotation import rotating_ranges
from .side_information import SideInformation
from .uncertainty import Generator, UncertaintySet

__all__ = ["ModelSet", "RateBox", "WindowCycle", "identify", "window_samples"]

#: Padding of every LP range (relative to its scale): HiGHS' feasibility tolerance is 1e-7.
_PAD = 1e-7


@dataclass(frozen=True, eq=False)
class WindowCycle:
    """One cycle of the window: its probe inputs and its samples' intervals.

    Attributes
    ----------
    inputs : ndarray, shape (m + 1, m)
    lower, upper : ndarray, shape (m + 2, n)
        Bounds of the cycle's true probe states (its consistent set).
    """

    inputs: FloatArray
    lower: FloatArray
    upper: FloatArray


def window_samples(cycles: Sequence[WindowCycle]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The window's inputs ``(N, m)`` and sample bounds ``(N + 1, n)``, oldest first (the
    shared sample of two consecutive cycles intersected)."""
    lo = [cycles[0].lower]
    hi = [cycles[0].upper]
    for c in cycles[1:]:
        lo[-1] = np.concatenate([lo[-1][:-1], np.maximum(lo[-1][-1:], c.lower[:1])])
        hi[-1] = np.concatenate([hi[-1][:-1], np.minimum(hi[-1][-1:], c.upper[:1])])
        lo.append(c.lower[1:])
        hi.append(c.upper[1:])
    inputs = np.concatenate([c.inputs for c in cycles])
    return inputs, np.concatenate(lo), np.concatenate(hi)


class RateBox(UncertaintySet):
    """Latest state ``x̄ = ŷ_(m+1) + d_(m+1)``, ``|d_(m+1),i| <= latest[i]``, and quotients
    ``(ŷ_(j+1) - ŷ_j + d_(j+1) - d_j) / ε = ν̂_j + δ_j``, ``|δ_j,i| <= rates[j, i]``.

    Parameters
    ----------
    latest : array_like, shape (n,)
    rates : array_like, shape (m + 1, n)
    eps : float
    """

    def __init__(self, latest: FloatArray, rates: FloatArray, eps: float) -> None:
        self.latest = as_array(latest, "latest")
        self.rates = as_array(rates, "rates")
        self.eps = float(eps)

    def generator(self, n_states: int, n_samples: int) -> Generator:
        """Columns: ``latest[i]`` on component ``i`` of every sample; ``-ε rates[l, i]`` on
        component ``i`` of samples ``0 … l`` (so the quotient of interval ``l`` moves alone)."""
        if self.latest.shape != (n_states,) or self.rates.shape != (n_samples - 1, n_states):
            raise DimensionError(
                f"RateBox holds {self.latest.shape} / {self.rates.shape}; the problem needs "
                f"({n_states},) / ({n_samples - 1}, {n_states})")
        cols = []
        for i in np.flatnonzero(self.latest > 0):
            col = np.zeros((n_samples, n_states))
            col[:, i] = self.latest[i]
            cols.append(col.reshape(-1))
        for l_, i in zip(*np.nonzero(self.rates > 0), strict=True):
            col = np.zeros((n_samples, n_states))
            col[: l_ + 1, i] = -self.eps * self.rates[l_, i]
            cols.append(col.reshape(-1))
        T = np.stack(cols, axis=1) if cols else np.zeros((n_samples * n_states, 0))
        return Generator(T, (1,) * T.shape[1])

    def sample_bounds(self, n_states: int) -> FloatArray:
        """Sample 0 moves most: ``latest + ε Σ_l rates[l]``."""
        return self.latest + self.eps * self.rates.sum(axis=0)

    def difference_bounds(self, n_states: int) -> FloatArray:
        """``ε max_l rates[l]``."""
        return self.eps * self.rates.max(axis=0)

    def _contains(self, d: FloatArray, tol: float) -> bool:
        rates = np.diff(d, axis=0) / self.eps
        return bool(np.all(np.abs(d[-1]) <= self.latest + tol)
                    and np.all(np.abs(rates) <= self.rates + tol))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "rate-box", "latest": self.latest.tolist(), "rates": self.rates.tolist(),
                "eps": self.eps}


@dataclass(frozen=True, eq=False)
class ModelSet:
    """The identified model set of one cycle.

    Attributes
    ----------
    latest_lower, latest_upper : ndarray, shape (n,)
        Bounds of the true latest state.
    rate_lower, rate_upper : ndarray, shape (m + 1, n)
        Bounds of ``F(x̄, w_j)`` at this cycle's probe inputs (learned components; the others
        keep the cycle's own quotient, radius 0: a predictor does not use them).
    cycles : int
        Cycles in the window.
    status : str
        ``"identified"``, ``"empty"`` (no model is consistent with the window: an assumption is
        false) or ``"unbounded"`` (the side information bounds no learning error over the
        window).
    """

    latest_lower: FloatArray
    latest_upper: FloatArray
    rate_lower: FloatArray
    rate_upper: FloatArray
    cycles: int
    status: str

    def observations(self, eps: float) -> FloatArray:
        """Virtual observations ``ŷ`` whose latest sample and quotients are the centres."""
        rates = 0.5 * (self.rate_lower + self.rate_upper)
        y = np.zeros((rates.shape[0] + 1, rates.shape[1]))
        y[-1] = 0.5 * (self.latest_lower + self.latest_upper)
        for j in range(rates.shape[0] - 1, -1, -1):
            y[j] = y[j + 1] - eps * rates[j]
        return y

    def uncertainty(self, eps: float) -> RateBox:
        """The set about :meth:`observations`."""
        return RateBox(0.5 * (self.latest_upper - self.latest_lower),
                       0.5 * (self.rate_upper - self.rate_lower), eps)

    @staticmethod
    def zero_learning_error(m1: int, n_blocks: int) -> LearningBound:
        """The learning bound of an identified set: the rates already bound ``F(x̄, w_j)``."""
        zeros = np.zeros((m1, n_blocks))
        return LearningBound(zeros, zeros, 0.0)

    def summary(self) -> dict[str, object]:
        """Record fields: status, window length, widths of the latest state and the rates."""
        return {"status": self.status, "cycles": self.cycles,
                "latest_width": (self.latest_upper - self.latest_lower).tolist(),
                "rate_width_max": (self.rate_upper - self.rate_lower).max(axis=0).tolist()}


def _ranges(w: FloatArray, lo: FloatArray, hi: FloatArray, eta: FloatArray, eps: float,
            probes: FloatArray) -> tuple[FloatArray, FloatArray, float, float] | None:
    """One component: the LP ranges of ``a + b · w_j`` at ``probes`` and of ``x_N``; None when
    the polytope is empty. The ``2 (m + 2)`` objectives are solved as one separable LP (one
    copy of the polytope per objective: each copy's optimum is that objective's)."""
    N, m = w.shape
    nv = 1 + m + N + 1
    A = np.zeros((2 * N, nv))
    idx = np.arange(N)
    A[idx, 0] = -eps
    A[idx, 1:1 + m] = -eps * w
    A[idx, 1 + m + idx] = -1.0
    A[idx, 2 + m + idx] = 1.0
    A[N:] = -A[:N]
    b = np.concatenate([eps * eta, eps * eta])
    bounds = [(None, None)] * (1 + m) + list(zip(lo.tolist(), hi.tolist(), strict=True))
    objectives = []
    for wj in probes:
        c = np.zeros(nv)
        c[0], c[1:1 + m] = 1.0, wj
        objectives += [c, -c]
    c = np.zeros(nv)
    c[-1] = 1.0
    objectives += [c, -c]
    k = len(objectives)
    res = linprog(np.concatenate(objectives), A_ub=sparse.block_diag([A] * k, format="csr"),
                  b_ub=np.tile(b, k), bounds=bounds * k, method="highs")
    if res.status != 0:
        return None
    values = np.array([float(objectives[i] @ res.x[i * nv:(i + 1) * nv]) for i in range(k)])
    rates, last = values[:-2].reshape(-1, 2), values[-2:]
    pad = _PAD * (1.0 + np.abs(rates).sum(axis=1)) / eps
    scale = 1.0 + float(np.max(np.abs(np.concatenate([lo, hi]))))
    return (rates[:, 0] - pad, -rates[:, 1] + pad, max(last[0] - _PAD * scale, lo[-1]),
            min(-last[1] + _PAD * scale, hi[-1]))


def identify(cycles: Sequence[WindowCycle], eps: float, learned: np.ndarray,
             side: SideInformation | None) -> ModelSet:
    """The model set consistent with every cycle of the window (the module docstring).

    Parameters
    ----------
    cycles : sequence of WindowCycle
        Consecutive cycles, oldest first; the last is the current one.
    eps : float
    learned : ndarray of bool, shape (n,)
        The components whose derivative a predictor uses (the others keep the current cycle's
        quotient with radius 0).
    side : SideInformation or None
    """
    inputs, lo, hi = window_samples(cycles)
    last = cycles[-1]
    n = lo.shape[1]
    centres = 0.5 * (last.lower + last.upper)
    own = np.diff(centres, axis=0) / eps
    rate_lo, rate_hi = own.copy(), own.copy()
    latest_lo, latest_hi = last.lower[-1].copy(), last.upper[-1].copy()
    learned = np.asarray(learned, dtype=bool).copy()
    rotation = None if side is None else side.rotation
    if rotation is not None and learned[list(rotation[:2])].all():
        turned = rotating_ranges(inputs, lo, hi, eps, rotation, last.inputs)
        if isinstance(turned, str):
            return ModelSet(latest_lo, latest_hi, own, own, len(cycles), turned)
        pair = list(rotation[:2])
        rate_lo[:, pair], rate_hi[:, pair], latest_lo[pair], latest_hi[pair] = turned
        learned[pair] = False
    eta = np.zeros((inputs.shape[0], n))
    if side is not None and learned.any():
        mid = 0.5 * (lo + hi)
        radius = 0.5 * (hi - lo)
        diff = (radius[1:] + radius[:-1]).max(axis=0)
        bound = interval_error_bound(inputs, (np.diff(mid, axis=0) / eps).T, eps, side, diff)
        H = sampled_error_bound(inputs, lo, hi, eps, side)
        if bound.finite:
            H = np.minimum(H, bound.H)
        if not np.all(np.isfinite(H)):
            return ModelSet(latest_lo, latest_hi, rate_lo, rate_hi, len(cycles), "unbounded")
        eta = H[:, side.block_of()]
    for i in np.flatnonzero(learned):
        got = _ranges(inputs, lo[:, i], hi[:, i], eta[:, i], eps, last.inputs)
        if got is None:
            return ModelSet(latest_lo, latest_hi, own, own, len(cycles), "empty")
        rate_lo[:, i], rate_hi[:, i], latest_lo[i], latest_hi[i] = got
    latest_hi = np.maximum(latest_hi, latest_lo)
    return ModelSet(latest_lo, latest_hi, rate_lo, rate_hi, len(cycles), "identified")
