"""The hard-constraint check points of one decision: predicted points, inflation radii
(goodness margin, tube, model-error radius), labels and the flown mask."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._validate import FloatArray
from .goodness import CheckSpec, Goodness
from .inputs import InputBox
from .learning import LearnedModel
from .model_error import LearningBound, learning_error_bound, model_error_radius
from .prediction import AffinePoints, Predictor, Schedule, predict_points
from .probing import ProbeDesign
from .side_information import SideInformation
from .uncertainty import UncertaintySet

__all__ = ["CheckPoints", "check_points"]


@dataclass(frozen=True, eq=False)
class CheckPoints:
    """The hard-constraint check points with their radii, labels and flown mask."""

    points: AffinePoints
    radius: FloatArray
    labels: tuple[str, ...]
    model_radius: FloatArray
    flown: np.ndarray
    model_error: dict[str, object]
    schedules: tuple[Schedule, ...] = ()
    spec: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


def _model_radii(
    model: LearnedModel, predictor: Predictor, specs: list[CheckSpec], flown: list[np.ndarray],
    decision_set: InputBox, input_set: InputBox, uncertainty: UncertaintySet | None,
    side: SideInformation, learning_bound: LearningBound | None = None,
) -> tuple[list[FloatArray], dict[str, object]]:
    """The model-error radius of every check point the side information covers.

    When the side information admits no finite bound over this cycle (the fixed point of the
    learning error has spectral radius >= 1), the radius is 0 and the cycle is recorded as
    ``"bounded": False`` with the reason: never an infinite or NaN obstacle inflation.
    """
    n = model.n_states
    sample = np.zeros(n) if uncertainty is None else uncertainty.sample_bounds(n)
    diff = np.zeros(n) if uncertainty is None else uncertainty.difference_bounds(n)
    bound = (learning_bound if learning_bound is not None
             else learning_error_bound(model, side, diff))
    if not bound.finite:
        return [np.zeros(s.times.size) for s in specs], {
            "bounded": False, "covers": side.covers, "max_radius": 0.0,
            "spectral_radius": bound.spectral_radius,
            "reason": (f"model error not bounded: the learning-error fixed point has spectral "
                       f"radius {bound.spectral_radius:.3g} >= 1 over this cycle (Lipschitz "
                       "constants too large for its length)")}
    norm = input_set.max_norm()
    radii = []
    for spec, mask in zip(specs, flown, strict=True):
        cover = mask if side.covers == "flown" else np.ones_like(mask)
        rho = np.zeros(spec.times.size)
        if np.any(cover):
            full = model_error_radius(model, predictor, spec.schedule, spec.times, decision_set,
                                      side, bound, sample, diff, norm)
            rho[cover] = full[cover]
        radii.append(rho)
    every = np.concatenate(radii) if radii else np.zeros(0)
    info: dict[str, object] = {
        "bounded": bool(bound.finite), "covers": side.covers,
        "max_radius": float(every.max()) if every.size else 0.0,
        "spectral_radius": bound.spectral_radius,
        "learning_error_max": float(np.max(bound.H)) if bound.finite else None}
    return radii, info


def check_points(
    model: LearnedModel, predictor: Predictor, goodness: Goodness, probes: ProbeDesign,
    decision_set: InputBox, input_set: InputBox, uncertainty: UncertaintySet | None,
    side: SideInformation | None, learning_bound: LearningBound | None = None,
) -> CheckPoints:
    """The hard-constraint check points, their inflation radii and labels (``learning_bound``:
    part 1 of the model-error radius when known already, e.g. zero for an identified model
    set, :mod:`robust_myopic.model_memory`)."""
    m = model.n_inputs
    specs = goodness.check_specs(predictor, probes, model.eps)
    flown_until = probes.n_probes * model.eps + 1e-9
    masks = [(s.label == "path") & (s.times <= flown_until) for s in specs]
    info: dict[str, object] = {"bounded": False, "reason": "model error not bounded"}
    if specs:
        checks = AffinePoints.concatenate(
            [predict_points(model, predictor, s.schedule, s.times) for s in specs]
        )
        if side is None:
            radii = [np.zeros(s.times.size) for s in specs]
        else:
            radii, info = _model_radii(model, predictor, specs, masks, decision_set, input_set,
                                       uncertainty, side, learning_bound)
        rho = np.concatenate(radii)
        radius = np.concatenate([s.radius for s in specs]) + rho
        labels = tuple(label for s in specs for label in [s.label] * s.times.size)
        spec = np.concatenate([np.full(s.times.size, i) for i, s in enumerate(specs)])
        return CheckPoints(checks, radius, labels, rho, np.concatenate(masks), info,
                       tuple(s.schedule for s in specs), spec)
    empty = np.zeros(0)
    n_d = model.n_states * (m + 2)
    checks = AffinePoints(
        empty, np.zeros((0, goodness.dim)), np.zeros((0, goodness.dim, m)),
        np.zeros((0, goodness.dim, n_d)), np.zeros((0, goodness.dim, n_d, m)),
    )
    if side is not None:
        info = {"bounded": True, "covers": side.covers, "max_radius": 0.0}
    return CheckPoints(checks, empty, (), empty, np.zeros(0, dtype=bool), info)
