"""Helpers shared by the scenario modules."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ...errors import GuaranteeWarning, InvalidParameterError
from ...sim.observation import ObservationModel, PerfectObservation, make_error_model
from ...uncertainty import Box

__all__ = ["controller_uncertainty", "guarantee_note", "scenario_observation", "warn_guarantee"]


def controller_uncertainty(
    controller: str, delta: float | None, n_states: int, component: int
) -> Box | None:
    """The uncertainty set of a scenario controller: None (nominal) or a box of radius Δ.

    Raises
    ------
    InvalidParameterError
        Unknown ``controller``; ``delta`` given for a nominal controller, or
        missing for a robust one.
    """
    if controller not in ("nominal", "robust"):
        raise InvalidParameterError(
            f"controller must be 'nominal' or 'robust', got {controller!r}"
        )
    if controller == "nominal":
        if delta is not None:
            raise InvalidParameterError(
                "delta was given for a nominal controller, which treats observations as truth; "
                "use controller='robust' or drop delta"
            )
        return None
    if delta is None:
        raise InvalidParameterError("a robust controller needs delta (the error bound, >= 0)")
    radii = np.zeros(n_states)
    radii[component] = float(delta)
    return Box(radii)


def scenario_observation(
    error: float, error_model: str, n_states: int, component: int,
    center: ArrayLike, position_index: Sequence[int], seed: int = 0,
) -> ObservationModel:
    """The observation model of a scenario run: perfect (``error == 0``) or ``error`` on one state.

    Parameters
    ----------
    error : float
        Error bound ``e`` on state ``component`` (0: perfect observations).
    error_model : str
        One of :data:`~robust_myopic.sim.observation.ERROR_MODELS`.
    n_states, component : int
        State dimension and the observed-with-error state index.
    center, position_index
        Obstacle centre and the position state indices (adversarial model).
    seed : int
        Seed of random error models.
    """
    if error == 0.0:
        return PerfectObservation(n_states)
    bound = np.zeros(n_states)
    bound[component] = float(error)
    return make_error_model(error_model, bound, seed=seed, center=center,
                            components=position_index)


def guarantee_note(controller: str, error: float | None, delta: float | None) -> str | None:
    """The reason the paper's guarantee does not apply to a run, or None when it does.

    A robust run is guaranteed safe only when its bound covers the true error
    bound, ``delta >= error``; nominal runs and runs with no known error bound
    have no such guarantee to lose (None).
    """
    if controller != "robust" or error is None or delta is None or delta >= error:
        return None
    return (
        f"robust bound delta = {delta:g} m is below the true error bound e = {error:g} m: the "
        "paper's guarantee (no consistent trajectory violates a hard constraint) needs "
        "delta >= e; give delta >= error (--delta-ratio >= 1)"
    )


def warn_guarantee(controller: str, error: float | None, delta: float | None) -> None:
    """Issue a :class:`~robust_myopic.errors.GuaranteeWarning` when ``delta < error``."""
    note = guarantee_note(controller, error, delta)
    if note is not None:
        warnings.warn(note, GuaranteeWarning, stacklevel=3)
