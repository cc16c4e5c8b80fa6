"""The checks of :class:`~robust_myopic.controller.MyopicController`'s arguments (each error
names the parameter and the fix)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validate import FloatArray, flag, positive_int
from .errors import DimensionError, InvalidParameterError, SteerabilityWarning, UsableBoxWarning
from .goodness import Goodness
from .inputs import InputBox
from .learning import LearnedModel, unmoved
from .outputs import OutputMap
from .prediction import Predictor
from .probing import ProbeDesign
from .side_information import SideInformation
from .uncertainty import Box, UncertaintySet

__all__ = ["check_arguments", "check_half_width", "check_output_map", "check_usable_box",
           "deprecated_options", "steerability"]


def check_arguments(goodness: Goodness, input_set: InputBox, probes: ProbeDesign,
                    predictor: Predictor, uncertainty: UncertaintySet | None,
                    side_information: SideInformation | None, memory: bool,
                    model_window: int) -> int:
    """Raise unless the controller's arguments fit together; returns the model window."""
    _check_types(goodness, input_set, probes, predictor, uncertainty, side_information, memory)
    window = positive_int(model_window, "model_window")
    if window > 1 and not isinstance(uncertainty, Box):
        raise InvalidParameterError(
            f"model_window > 1 needs a Box uncertainty set (the window's sample intervals), "
            f"got {type(uncertainty).__name__}; give uncertainty=Box(radii) or "
            "model_window=1")
    if probes.n_inputs != input_set.dim:
        raise DimensionError(
            f"probes have {probes.n_inputs} inputs but input_set has {input_set.dim}"
        )
    if predictor.dim != goodness.dim:
        raise DimensionError(
            f"predictor gives {predictor.dim}-D positions but goodness is {goodness.dim}-D"
        )
    return window


def check_half_width(value: ArrayLike | None, m: int, name: str = "rate_limit"
                     ) -> FloatArray | None:
    """A per-input half-width (the rate limit, the fallback radius) as a positive vector of
    ``m`` entries (None: none)."""
    if value is None:
        return None
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (m,)).copy()
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(
            f"{name} must be a positive number or {m} of them (one per input), got "
            f"{value!r}") from exc
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidParameterError(
            f"{name} must be finite and > 0 for every input, got {arr.tolist()}; give "
            "None for no limit")
    return arr


def _check_types(goodness: Goodness, input_set: InputBox, probes: ProbeDesign,
                 predictor: Predictor, uncertainty: UncertaintySet | None,
                 side_information: SideInformation | None, memory: bool) -> None:
    """The controller's arguments have the right types (the error names the fix)."""
    if not isinstance(goodness, Goodness):
        raise InvalidParameterError(f"goodness must be a Goodness, got {type(goodness)}")
    if not isinstance(input_set, InputBox):
        raise InvalidParameterError(f"input_set must be an InputBox, got {type(input_set)}")
    if not isinstance(probes, ProbeDesign):
        raise InvalidParameterError(f"probes must be a ProbeDesign, got {type(probes)}")
    if not isinstance(predictor, Predictor):
        raise InvalidParameterError(f"predictor must be a Predictor, got {type(predictor)}")
    if uncertainty is not None and not isinstance(uncertainty, UncertaintySet):
        raise InvalidParameterError(
            f"uncertainty must be an UncertaintySet (Box, Ellipsoid, Bias) or None, "
            f"got {type(uncertainty).__name__}"
        )
    if side_information is not None and not isinstance(side_information, SideInformation):
        raise InvalidParameterError(
            f"side_information must be a SideInformation or None, got "
            f"{type(side_information).__name__}")
    flag(memory, "memory")
    if memory and not isinstance(uncertainty, Box):
        raise InvalidParameterError(
            f"memory=True needs a Box uncertainty set (per-sample intervals to intersect), "
            f"got {type(uncertainty).__name__}; give uncertainty=Box(radii) or "
            "memory=False")


def check_usable_box(input_set: InputBox, decision_set: InputBox) -> None:
    """Warn (:class:`~robust_myopic.errors.UsableBoxWarning`) for every input whose admissible
    range holds zero inside it while the probes' usable box does not."""
    lo, hi = input_set.lower, input_set.upper
    dlo, dhi = decision_set.lower, decision_set.upper
    lost = [i for i in range(input_set.dim)
            if lo[i] < 0.0 < hi[i] and not dlo[i] <= 0.0 <= dhi[i]]
    if lost:
        warnings.warn(
            f"the probes leave inputs {lost} no zero: the usable box is "
            f"[{dlo.tolist()}, {dhi.tolist()}] inside U = [{lo.tolist()}, {hi.tolist()}], so "
            "the controller can never command them to zero (it cannot stop or hold still); "
            "centre the probes, make them smaller in those inputs, or widen U",
            UsableBoxWarning, stacklevel=3)


def deprecated_options(formulation_options: dict[str, Any] | None,
                       solver_options: dict[str, Any] | None) -> dict[str, Any] | None:
    """The formulation's options, from ``solver_options`` (their deprecated name, warned)."""
    if solver_options is None:
        return formulation_options
    if formulation_options is not None:
        raise InvalidParameterError(
            "give formulation_options only (solver_options is its deprecated name)")
    warnings.warn("MyopicController(solver_options=...) is deprecated: the options "
                  "belong to the formulation; pass formulation_options=...",
                  DeprecationWarning, stacklevel=3)
    return solver_options


def check_output_map(output_map: OutputMap | None, memory: bool, model_window: int,
                     side_information: SideInformation | None) -> None:
    """An output map is an :class:`~robust_myopic.outputs.OutputMap` and goes without the
    state-side options (memory, a model window, side information)."""
    if output_map is None:
        return
    if not isinstance(output_map, OutputMap):
        raise InvalidParameterError(
            f"output_map must be an OutputMap or None, got {type(output_map).__name__}")
    used = [name for name, on in (("memory=True", memory), ("model_window > 1", model_window > 1),
                                  ("side_information", side_information is not None)) if on]
    if used:
        raise InvalidParameterError(
            f"output_map does not go with {', '.join(used)}: the set memory and the window "
            "identify observed states, and side information bounds the learned dynamics in "
            "the learned coordinates, which an output's dynamics do not have in general; "
            "drop those arguments, or make the outputs state components of the plant")


def steerability(model: LearnedModel, predictor: Predictor) -> dict[str, list[int]]:
    """Warn (:class:`~robust_myopic.errors.SteerabilityWarning`) when the first cycle's learned
    gain shows a predicted row no input moves or an input that moves none; returns both."""
    rows, inputs = unmoved(model, predictor.driven)
    what = predictor.name
    if rows:
        warnings.warn(
            f"state rows {rows} of the {what} predictor are moved by no input (their learned "
            "gain is zero in the first cycle): the controller cannot steer them; steer a "
            "point every input moves (a unicycle: a point ahead of its axle) or predict "
            "other rows", SteerabilityWarning, stacklevel=3)
    if inputs:
        warnings.warn(
            f"inputs {inputs} move none of the rows {list(predictor.driven)} the "
            f"{what} predictor uses (their learned gain is zero in the first cycle): the "
            "decision cannot use them; predict rows they move (a unicycle's turn rate moves "
            "a point ahead of its axle, not the axle) or check the plant's input matrix",
            SteerabilityWarning, stacklevel=3)
    return {"rows": rows, "inputs": inputs}
