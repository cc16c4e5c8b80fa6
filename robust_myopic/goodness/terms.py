"""Goodness terms evaluated at one predicted point: target distance and obstacle repulsion."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_vector, positive_float

__all__ = ["ObstacleRepulsion", "TargetDistance"]


@dataclass(frozen=True, eq=False)
class TargetDistance:
    """The term ``-weight ‖p - target‖²`` (concave in p).

    Parameters
    ----------
    target : array_like
        Target position ``r_f``.
    weight : float, optional
        Positive weight (default 1).
    time : float, optional
        Look-ahead time of the predicted point (default: the goodness horizon).
    """

    target: FloatArray
    weight: float = 1.0
    time: float | None = None

    def __init__(
        self, target: ArrayLike, weight: float = 1.0, time: float | None = None
    ) -> None:
        object.__setattr__(self, "target", as_vector(target, "target"))
        object.__setattr__(self, "weight", positive_float(weight, "weight"))
        object.__setattr__(self, "time", None if time is None else positive_float(time, "time"))

    #: Concave in the point (its worst case over a box is at a vertex).
    concave = True

    def value(self, points: FloatArray) -> FloatArray:
        """Term value at ``points`` (last axis = position)."""
        diff = points - self.target
        return -self.weight * np.einsum("...i,...i->...", diff, diff)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "target", "target": self.target.tolist(), "weight": self.weight,
                "time": self.time}


@dataclass(frozen=True, eq=False)
class ObstacleRepulsion:
    """The term ``-tau / ‖p - center‖²`` (``-inf`` at the centre).

    Parameters
    ----------
    center : array_like
        Repulsion centre ``r_B``.
    tau : float
        Non-negative weight τ (the paper uses 150 in Example 1, 15000 at Bennu).
    time : float, optional
        Look-ahead time (default: the goodness horizon).
    """

    center: FloatArray
    tau: float
    time: float | None = None

    def __init__(self, center: ArrayLike, tau: float, time: float | None = None) -> None:
        object.__setattr__(self, "center", as_vector(center, "center"))
        object.__setattr__(self, "tau", positive_float(tau, "tau", allow_zero=True))
        object.__setattr__(self, "time", None if time is None else positive_float(time, "time"))

    #: Neither concave nor convex in the point.
    concave = False

    def value(self, points: FloatArray) -> FloatArray:
        """Term value at ``points``."""
        diff = points - self.center
        sq = np.einsum("...i,...i->...", diff, diff)
        out = np.full(sq.shape, -np.inf)
        np.divide(-self.tau, sq, out=out, where=sq > 0)
        if self.tau == 0.0:
            out[...] = 0.0
        return out

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "repulsion", "center": self.center.tolist(), "tau": self.tau,
                "time": self.time}
