"""Hard-constraint check specifications: which predicted points are tested, and how inflated."""

from dataclasses import dataclass

from .._validate import FloatArray
from ..prediction import Schedule

__all__ = ["CheckSpec"]


@dataclass(frozen=True, eq=False)
class CheckSpec:
    """A group of hard-constraint check points.

    Attributes
    ----------
    label : str
        ``"path"`` (flown probe sequence), ``"point"`` or ``"tube"``.
    schedule : Schedule
        Input offsets relative to the decision and their durations.
    times : ndarray
        Check times after the decision.
    radius : ndarray
        Inflation of the obstacle at each check time (margin + tube radius).
    """

    label: str
    schedule: Schedule
    times: FloatArray
    radius: FloatArray
