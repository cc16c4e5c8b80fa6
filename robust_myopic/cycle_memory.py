"""What the controller carries from one cycle to the next: the consistent set's prior (state
memory, :mod:`robust_myopic.memory`) and the window of cycles its model is identified from
(model memory, :mod:`robust_myopic.model_memory`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ._validate import FloatArray
from .inputs import InputBox
from .learning import LearnedModel
from .memory import ConsistentSet, Prior, intersect, propagate
from .model_error import LearningBound
from .model_memory import ModelSet, WindowCycle, identify
from .prediction import MechanicalPredictor, Predictor
from .probing import ProbeDesign
from .side_information import SideInformation
from .uncertainty import Box, UncertaintySet

__all__ = ["CycleMemory", "CycleSets"]


@dataclass(frozen=True, eq=False)
class CycleSets:
    """The sets one cycle's problem is built from.

    Attributes
    ----------
    consistent : ConsistentSet
        The probe states' intervals (after the state memory's intersection).
    model_set : ModelSet or None
        The model identified over the window (None: one-cycle learning).
    observations : ndarray, shape (m + 2, n)
        What the model is learned from: the consistent set's centres, or the model set's
        virtual observations when it was identified.
    uncertainty : UncertaintySet
        The set about ``observations``.
    learning_bound : LearningBound or None
        Part 1 of the model-error radius when known already (zero for an identified set).
    window : tuple of WindowCycle
        The window including this cycle (committed after the decision).
    """

    consistent: ConsistentSet
    model_set: ModelSet | None
    observations: FloatArray
    uncertainty: UncertaintySet
    learning_bound: LearningBound | None
    window: tuple[WindowCycle, ...]

    def summary(self) -> dict[str, object]:
        """The record's ``consistent_set`` fields (with ``model_set`` when identified)."""
        out: dict[str, object] = dict(self.consistent.summary())
        out["model_set"] = None if self.model_set is None else self.model_set.summary()
        return out


class CycleMemory:
    """State memory (``state``) and model memory over ``window`` cycles for a ``Box`` set."""

    def __init__(self, box: Box, state: bool, window: int, predictor: Predictor,
                 probes: ProbeDesign, input_set: InputBox,
                 side: SideInformation | None) -> None:
        self.box, self.state, self.window = box, state, int(window)
        self.predictor, self.probes, self.input_set, self.side = (predictor, probes, input_set,
                                                                  side)
        self._prior: Prior | None = None
        self._cycles: tuple[WindowCycle, ...] = ()

    def reset(self) -> None:
        """Forget the prior and the window."""
        self._prior = None
        self._cycles = ()

    def sets(self, observations: FloatArray, inputs: FloatArray, eps: float) -> CycleSets:
        """This cycle's sets from its observations (pure: nothing is carried until
        :meth:`commit`)."""
        n = observations.shape[1]
        radii = self.box.full_radii(n, observations.shape[0])
        cset = intersect(observations, radii, self._prior if self.state else None)
        current = WindowCycle(np.asarray(inputs, dtype=float), cset.centers - cset.radii,
                              cset.centers + cset.radii)
        window = (*self._cycles, current)[-self.window:]
        base = CycleSets(cset, None, cset.centers, cset.uncertainty, None, window)
        if len(window) < 2:
            return base
        learned = np.ones(n, dtype=bool)
        if isinstance(self.predictor, MechanicalPredictor):
            learned[list(self.predictor.position)] = False
        mset = identify(window, eps, learned, self.side)
        if mset.status != "identified":
            return CycleSets(cset, mset, cset.centers, cset.uncertainty, None, window)
        bound = None if self.side is None else ModelSet.zero_learning_error(
            inputs.shape[0], self.side.n_blocks)
        return CycleSets(cset, mset, mset.observations(eps), mset.uncertainty(eps), bound,
                         window)

    def commit(self, sets: CycleSets, model: LearnedModel, u: FloatArray) -> None:
        """Carry this cycle to the next: the window, and (state memory) the prior at the
        applied input ``u`` from the set ``model`` was learned with."""
        self._cycles = sets.window if self.window > 1 else ()
        self._prior = None
        if self.state:
            cset = sets.consistent
            mset = sets.model_set
            if mset is not None and mset.status == "identified":  # its latest state is tighter
                centers, radii = cset.centers.copy(), cset.radii.copy()
                centers[-1] = 0.5 * (mset.latest_lower + mset.latest_upper)
                radii[-1] = 0.5 * (mset.latest_upper - mset.latest_lower)
                cset = replace(cset, centers=centers, radii=radii)
            self._prior = propagate(model, self.predictor, self.probes, u, cset, self.side,
                                    self.input_set, sets.uncertainty, sets.learning_bound)
