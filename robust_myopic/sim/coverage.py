"""Is the certificate's set the truth's? The realised observation errors against the
controller's set, and the error model's bound against it (a warning before the run)."""

from __future__ import annotations

import warnings

import numpy as np

from .._validate import FloatArray
from ..containment import covers
from ..controller import MyopicController
from ..errors import GuaranteeWarning
from ..outputs import OutputMap
from .observation import ObservationModel

__all__ = ["errors_in_set", "warn_uncovered"]


def errors_in_set(controller: MyopicController, errors: FloatArray) -> bool:
    """Whether a cycle's realised observation errors ``e`` (``(m + 2, n)``, ``y = x + e``)
    lie in the controller's uncertainty set (the perturbations ``d = -e``; ``{0}`` for a
    nominal controller). With memory, whether the true states ``y - e`` lie in the cycle's
    consistent set (:attr:`MyopicController.last_set`). With an output map, whether the
    true outputs' perturbations ``h(y - e) - h(y)`` lie in the cycle's output set (when the
    cycle's observations were not mapped — a non-finite one —, the state set is asked)."""
    cset = controller.last_set
    if controller.output_map is not None and controller.last_observations is not None:
        return _outputs_in_set(controller, controller.output_map, controller.last_observations,
                               errors)
    if cset is not None and cset.observations.shape == np.shape(errors):
        return cset.contains(cset.observations - errors)
    if controller.uncertainty is None:
        return bool(np.all(errors == 0))
    return controller.uncertainty.contains(-errors, tol=1e-9)


def warn_uncovered(controller: MyopicController, model: ObservationModel, n: int) -> None:
    """Warn when the error model's stated bound is not inside the controller's set."""
    if controller.uncertainty is None or not np.any(model.bound):
        return
    samples = controller.n_inputs + 2
    covered = covers(controller.uncertainty, model.error_set(), n, samples)
    if covered is False:
        warnings.warn(
            f"the {model.name} observation-error model (bound {model.bound.tolist()}) is not "
            f"covered by the controller's uncertainty set {controller.uncertainty.to_dict()}: "
            "the certificate does not cover the errors this run may realise; give a set that "
            "contains the error model (e.g. Box with radii >= the bound; a Bias covers only "
            "a constant offset)", GuaranteeWarning, stacklevel=3)


def _outputs_in_set(controller: MyopicController, output_map: OutputMap, observed: FloatArray,
                    errors: FloatArray) -> bool:
    """The output perturbations ``h(x) - h(y)`` of the true states ``x = y - e`` against the
    cycle's :class:`~robust_myopic.outputs.ImageSet` (zero for a nominal controller)."""
    if np.shape(errors) != observed.shape:
        return False
    dy = output_map.outputs(observed - errors) - output_map.outputs(observed)
    unc = controller.cycle_uncertainty
    if unc is None:
        return bool(np.all(dy == 0))
    return unc.contains(dy, tol=1e-9)
