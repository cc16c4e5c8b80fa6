"""Helpers shared by the scenario modules."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidParameterError
from ..sensing.uncertainty import Box

__all__ = ["controller_uncertainty"]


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
