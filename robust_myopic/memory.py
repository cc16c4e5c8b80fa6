"""State memory: the consistent set carried from one cycle to the next.

Without memory the set of true probe states is re-centred every cycle on the newest
observations, ``x_k ∈ [y_k - r_k, y_k + r_k]`` (a :class:`~robust_myopic.uncertainty.Box`),
so it jumps with every change of the error. With memory it is intersected, sample by
sample and component by component, with the previous cycle's set pushed through the
learned model over the path that was flown and widened by the model-error bound:

.. math::

    x_k \\in [y_k - r_k,\\ y_k + r_k] \\cap
    \\big[\\hat x_k^- - s_k - ρ_k,\\ \\hat x_k^- + s_k + ρ_k\\big],

with ``x̂⁻_k ± s_k`` the interval of the previous model's whole-state prediction at the
applied input over the previous set (exact: the prediction is affine in the previous
set's variable) and ``ρ_k`` the per-block bound of
:func:`~robust_myopic.model_error.model_error_blocks`. Both sets contain the true state
when their assumptions hold (the observation errors inside the Box, the plant inside the
side information), so the intersection does; its outer box is a ``Box`` again (per-sample
radii about shifted centres), so every formulation uses it unchanged. The derivation,
what is exact and what is conservative, is ``formulations/memory.md``.

Without side information ``ρ_k = 0``: the memory is then sound only for a plant that is
exactly control-affine over a cycle (recorded as ``"model_error_bounded": False``). An
empty intersection proves an assumption false; the cycle then uses the observation set
alone (``status="empty"``), never an empty set.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import FloatArray
from .inputs import InputBox
from .learning import LearnedModel
from .model_error import LearningBound, learning_error_bound, model_error_blocks
from .prediction import (
    FirstOrderPredictor,
    MechanicalPredictor,
    Predictor,
    Schedule,
    predict_points,
)
from .probing import ProbeDesign
from .side_information import SideInformation
from .uncertainty import Box, UncertaintySet, block_slices, support

__all__ = ["ConsistentSet", "Prior", "intersect", "predict_states", "propagate"]

#: Smallest radius kept, relative to the observation radius (an intersection that touches
#: in one point would drop an uncertain scalar and change every formulation's structure).
_RADIUS_FLOOR = 1e-6

#: Slack of the emptiness test (m), for round-off in the propagated interval.
_EMPTY_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Prior:
    """What the previous cycle says about the next cycle's true probe states.

    Attributes
    ----------
    lower, upper : ndarray, shape (m + 2, n)
        Bounds of every true state of the next cycle (sample 0 is this cycle's latest).
    model_error : ndarray, shape (m + 2, n)
        The model-error widening included in the bounds (zeros without side information).
    bounded : bool
        Whether the side information bounded the model error (False: exactly
        control-affine plant assumed).
    """

    lower: FloatArray
    upper: FloatArray
    model_error: FloatArray
    bounded: bool


@dataclass(frozen=True, eq=False)
class ConsistentSet:
    """The consistent set of one cycle's probe states: ``x_k ∈ centers_k ± radii_k``.

    Attributes
    ----------
    observations : ndarray, shape (m + 2, n)
    observed_radii : ndarray, shape (m + 2, n)
        The observation set's radii (the controller's ``Box``).
    centers, radii : ndarray, shape (m + 2, n)
        The set after the intersection (equal to the observations and their radii without
        a prior).
    status : str
        ``"memoryless"`` (no prior: first cycle, after a reset, or memory off),
        ``"intersected"`` or ``"empty"`` (the prior and the observations disagree: an
        assumption is false; the observation set is used).
    model_error_bounded : bool or None
        Whether the prior's model error was bounded (None without a prior).
    """

    observations: FloatArray
    observed_radii: FloatArray
    centers: FloatArray
    radii: FloatArray
    status: str
    model_error_bounded: bool | None = None

    @property
    def uncertainty(self) -> Box:
        """The set as perturbations of :attr:`centers` (per-sample radii)."""
        return Box(self.radii)

    def contains(self, states: FloatArray, tol: float = 1e-9) -> bool:
        """Are the ``(m + 2, n)`` true states inside the set."""
        return bool(np.all(np.abs(np.asarray(states) - self.centers) <= self.radii + tol))

    def summary(self) -> dict[str, Any]:
        """Per-cycle record fields: widths (m) of the latest sample per component before and
        after the intersection, its centre after, and the mean widths over the cycle's
        samples."""
        return {
            "status": self.status,
            "model_error_bounded": self.model_error_bounded,
            "width_before": (2.0 * self.observed_radii[-1]).tolist(),
            "width_after": (2.0 * self.radii[-1]).tolist(),
            "center": self.centers[-1].tolist(),
            "mean_width_before": float(2.0 * self.observed_radii.mean()),
            "mean_width_after": float(2.0 * self.radii.mean()),
        }


def intersect(observations: FloatArray, radii: FloatArray, prior: Prior | None) -> ConsistentSet:
    """The consistent set of one cycle: the observation box, intersected with ``prior``.

    Parameters
    ----------
    observations : ndarray, shape (m + 2, n)
    radii : ndarray, shape (m + 2, n)
        The observation set's radii (``Box.full_radii``).
    prior : Prior or None
    """
    obs = np.asarray(observations, dtype=float)
    rad = np.asarray(radii, dtype=float)
    if prior is None or prior.lower.shape != obs.shape:
        return ConsistentSet(obs, rad, obs, rad, "memoryless")
    lo = np.maximum(obs - rad, prior.lower)
    hi = np.minimum(obs + rad, prior.upper)
    if np.any(lo > hi + _EMPTY_TOL * (1.0 + np.abs(obs))):
        return ConsistentSet(obs, rad, obs, rad, "empty", prior.bounded)
    hi = np.maximum(hi, lo)
    centers = np.where(rad > 0, 0.5 * (lo + hi), obs)
    new = np.where(rad > 0, np.maximum(0.5 * (hi - lo), _RADIUS_FLOOR * rad), 0.0)
    return ConsistentSet(obs, rad, centers, new, "intersected", prior.bounded)


def _state_parts(predictor: Predictor, n: int) -> list[tuple[Predictor, list[int]]]:
    """Predictors of the whole state: the mechanical predictor's positions kinematic, every
    other component first-order (what :func:`~robust_myopic.model_error.model_error_blocks`
    bounds)."""
    if isinstance(predictor, MechanicalPredictor):
        pos = list(predictor.position)
        rest = [i for i in range(n) if i not in pos]
        return [(MechanicalPredictor(pos, predictor.velocity), pos),
                (FirstOrderPredictor(rest), rest)]
    return [(FirstOrderPredictor(range(n)), list(range(n)))]


def predict_states(
    model: LearnedModel, predictor: Predictor, schedule: Schedule, times: FloatArray,
    u: FloatArray, T: FloatArray, blocks: tuple[int, ...],
) -> tuple[FloatArray, FloatArray]:
    """The whole-state prediction at ``times`` under ``u`` and ``schedule`` over the set
    ``d = T z``: its centre and the exact half-width per component (its support), both of
    shape ``(P, n)``."""
    n = model.n_states
    tau = np.asarray(times, dtype=float)
    center = np.zeros((tau.size, n))
    half = np.zeros((tau.size, n))
    slices = block_slices(blocks)
    for part, idx in _state_parts(predictor, n):
        pts = predict_points(model, part, schedule, tau).with_generator(T)
        center[:, idx] = pts.center(u)
        half[:, idx] = support(pts.generators(u), slices)
    return center, half


def propagate(
    model: LearnedModel, predictor: Predictor, probes: ProbeDesign, u: FloatArray,
    cset: ConsistentSet, side: SideInformation | None, input_set: InputBox,
    uncertainty: UncertaintySet | None = None, bound: LearningBound | None = None,
) -> Prior:
    """The prior of the next cycle: this cycle's set pushed through ``model`` over the probe
    sequence at the applied input ``u``, widened by the model-error bound of ``side`` (zero
    without side information). The set is ``uncertainty`` about ``model``'s observations
    (default: ``cset``'s box; a :class:`~robust_myopic.model_memory.RateBox` with model memory,
    whose ``bound`` is then zero); sample 0 of the next cycle is ``cset``'s latest sample."""
    n, eps = model.n_states, model.eps
    m1 = probes.n_probes
    schedule = Schedule(np.asarray(probes.offsets, dtype=float), np.full(m1, eps))
    times = np.asarray(eps * np.arange(m1 + 1), dtype=float)
    box = uncertainty if uncertainty is not None else cset.uncertainty
    gen = box.generator(n, m1 + 1)
    center, half = predict_states(model, predictor, schedule, times, u, gen.T, gen.blocks)
    widen = np.zeros((times.size, n))
    bounded = False
    if side is not None:
        diff = box.difference_bounds(n)
        if bound is None:
            bound = learning_error_bound(model, side, diff)
        blocks = model_error_blocks(model, predictor, schedule, times, u, side, bound,
                                    box.sample_bounds(n), diff, input_set.max_norm())
        bounded = bool(np.all(np.isfinite(blocks)))
        widen = blocks[:, side.block_of()] if bounded else np.full((times.size, n), np.inf)
    # sample 0 of the next cycle is this cycle's latest sample: its interval exactly
    center[0], half[0], widen[0] = cset.centers[-1], cset.radii[-1], 0.0
    return Prior(center - half - widen, center + half + widen, widen, bounded)
