"""Closed-form geometry shared by the obstacle pieces and the exact safety test.

* :func:`unit_vector` and :func:`inplane_unit` — normalisation with a defined
  answer at degenerate inputs;
* :func:`rim` and :func:`cap_distance` — a ball cut by one half-space (the
  half-disk of Example 1, a cap in 3-D): its rim circle and the exact distance
  from outside points;
* :class:`Surface` — what a path can touch down on (the truth's mesh in the
  simulator, the map in the landing term);
* :func:`golden_section` — a vectorised golden-section search for the minimum
  of a unimodal (e.g. convex) function on intervals.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from ._validate import FloatArray, as_vector
from .errors import InvalidParameterError

__all__ = ["Surface", "cap_distance", "golden_section", "inplane_unit", "rim", "unit_vector"]


class Surface(Protocol):
    """A surface that paths can cross (a body's mesh: the truth's, or the controller's map)."""

    def first_intersection(
        self, start: FloatArray, end: FloatArray
    ) -> tuple[int | None, float, FloatArray | None]:
        """First segment crossing: (index, parameter in [0, 1], point) or (None, nan, None)."""
        ...

#: The golden ratio's fractional part, ``(√5 - 1) / 2``.
GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def unit_vector(vector: ArrayLike, name: str) -> FloatArray:
    """``vector / ‖vector‖``; a zero vector is an error naming ``name``."""
    v = as_vector(vector, name)
    norm = float(np.linalg.norm(v))
    if norm == 0.0:
        raise InvalidParameterError(f"{name} must be a non-zero vector")
    return v / norm


def inplane_unit(v: FloatArray, n: FloatArray, spare_weight: float) -> FloatArray:
    """Unit vectors of the components of ``v`` orthogonal to the unit normal ``n``.

    Where that component is below floating-point noise (``v`` along ``n``),
    returns a fixed unit vector orthogonal to ``n`` times ``spare_weight``
    (any rim point is then equally close or extreme).
    """
    inplane = v - (v @ n)[..., None] * n
    norm = np.linalg.norm(inplane, axis=-1, keepdims=True)
    scale = np.linalg.norm(v, axis=-1, keepdims=True)
    spare = np.zeros_like(n)
    spare[np.argmin(np.abs(n))] = 1.0
    spare -= (spare @ n) * n
    spare /= np.linalg.norm(spare)
    ok = norm > 1e-9 * np.maximum(scale, 1e-300)
    unit = inplane / np.where(ok, norm, 1.0)
    unit = unit - (unit @ n)[..., None] * n
    unit = unit / np.maximum(np.linalg.norm(unit, axis=-1, keepdims=True), 1e-300)
    return np.where(ok, unit, spare_weight * spare)


def rim(center: FloatArray, radius: float, normal: FloatArray,
        offset: float) -> tuple[FloatArray, float]:
    """Centre and radius of the circle where ``n·p = b`` cuts the sphere ``‖p - c‖ = R``."""
    h = offset - float(center @ normal)
    return center + h * normal, float(np.sqrt(max(radius * radius - h * h, 0.0)))


def cap_distance(center: FloatArray, radius: float, normal: FloatArray, offset: float,
                 p: FloatArray) -> FloatArray:
    """Distance from outside points ``p`` to ``{‖q - c‖ <= R, n·q >= b}``, in meridian coordinates.

    The set is symmetric about the axis through the centre along the normal,
    so with height ``h = n·(p - c)`` and radial distance ``r`` it is
    ``{r² + h² <= R², h >= h0}``; the closest point is on the sphere, on the
    plane, or on the rim ``(r0, h0)``.
    """
    rel = p - center
    h = rel @ normal
    r = np.sqrt(np.maximum(np.einsum("...i,...i->...", rel, rel) - h * h, 0.0))
    h0 = offset - float(center @ normal)
    r0 = np.sqrt(max(radius * radius - h0 * h0, 0.0))
    dist_c = np.hypot(r, h)
    rim_distance = np.hypot(r - r0, h - h0)
    tol = 1e-12 * (1.0 + radius)
    on_sphere = (dist_c >= radius - tol) & (h * radius >= h0 * dist_c - tol)
    on_plane = (h <= h0 + tol) & (r <= r0 + tol)
    best = np.where(on_sphere, np.minimum(rim_distance, np.maximum(dist_c - radius, 0.0)),
                    rim_distance)
    return np.where(on_plane, np.minimum(best, np.maximum(h0 - h, 0.0)), best)


def golden_section(
    f: Callable[[FloatArray], FloatArray], lo: FloatArray, hi: FloatArray, iterations: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Vectorised golden-section search for the minimum of unimodal ``f`` on ``[lo, hi]``.

    Each iteration shrinks every bracket by :data:`GOLDEN` with one new
    evaluation of ``f`` per interval (one call of ``f`` on every interval's new
    point; the other interior point and its value are kept). ``f`` must act
    elementwise. Returns the final ``(lo, hi, x1, x2, f(x1), f(x2))`` with
    ``lo <= x1 <= x2 <= hi``.
    """
    x1 = hi - GOLDEN * (hi - lo)
    x2 = lo + GOLDEN * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        left = f1 <= f2
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        # left: the bracket is [lo, x2], x1 becomes its upper interior point
        new = np.where(left, hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo))
        f_new = f(new)
        x2, x1 = np.where(left, x1, new), np.where(left, new, x2)
        f2, f1 = np.where(left, f1, f_new), np.where(left, f_new, f2)
    return lo, hi, x1, x2, f1, f2
