"""Scene builders: obstacles assembled from the shapes for a landing site.

:func:`ring_of_balls` (a ring of balls about the approach axis) and
:func:`glideslope_guard` (the approach funnel of polytope wedges about the site, with its
profile :func:`glideslope_height`). They build :class:`~.union.Union` objects of the shape
classes and hold no geometry of their own.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_vector, positive_float, positive_int
from ..errors import DimensionError, InvalidParameterError
from ..geometry import unit_vector
from .convex import Ball
from .polytope import Polytope
from .union import Union

__all__ = ["glideslope_guard", "glideslope_height", "ring_of_balls"]


def ring_of_balls(center: ArrayLike, normal: ArrayLike, distance: float, radius: float,
                  count: int) -> Union:
    """``count`` balls of ``radius`` centred on the circle of ``distance`` about ``center`` in
    the plane orthogonal to ``normal`` (an approach guard: seen as an obstacle, it keeps every
    consistent path out of the ring, so arrivals near ``center`` come down through the corridor
    of radius ``distance - radius`` about the normal).
    """
    c = as_vector(center, "center")
    n = unit_vector(normal, "normal")
    if n.size != c.size or c.size != 3:
        raise DimensionError(f"ring_of_balls needs 3-D center and normal, got {c.size}, {n.size}")
    d = positive_float(distance, "distance")
    r = positive_float(radius, "radius")
    k = positive_int(count, "count", minimum=3)
    if r >= d:
        raise InvalidParameterError(
            f"radius ({r}) must be below distance ({d}) to leave a corridor about the axis")
    spare = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = spare - (spare @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    angles = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False)
    return Union([Ball(c + d * (np.cos(a) * e1 + np.sin(a) * e2), r) for a in angles])


def glideslope_height(lateral: ArrayLike, apex_radius: float, slope: float, height: float,
                      far_slope: float = 0.0) -> FloatArray:
    """The guard's profile ``f(ℓ) = min(slope (ℓ - ρ), height + far_slope (ℓ - ℓ_k))``,
    ``ρ = apex_radius``, ``ℓ_k = ρ + height / slope``: the guard's top above the site's
    plane at distance ℓ from the site's normal axis (negative inside the apex circle)."""
    ell = np.asarray(lateral, dtype=float)
    knee_at = apex_radius + height / slope
    return np.minimum(slope * (ell - apex_radius), height + far_slope * (ell - knee_at))


def glideslope_guard(
    site: ArrayLike, normal: ArrayLike, apex_radius: float = 2.0, slope: float = 1.0,
    height: float = 4.0, extent: float = 40.0, far_slope: float = 0.0, sectors: int = 12,
) -> Union:
    """The approach guard: a funnel about the landing site, above its plane.

    The guarded region is ``{0 <= h <= f(ℓ), ℓ <= extent}`` with ``h = n·(p - r_f)``,
    ``ℓ`` the distance from the site's normal axis and ``f`` =
    :func:`glideslope_height`: rising with ``slope`` from the apex circle of
    radius ``apex_radius`` up to ``height``, then flat, rising gently or (a
    negative ``far_slope``) falling to the plane as a ramp out to ``extent``.

    As an obstacle of the robust controller it keeps every consistent trajectory
    off the ground around the site: the consistent positions at a check point (a
    vertical segment of length 2Δ for an error on z) may not meet ``[0, f(ℓ)]``,
    so wherever a consistent trajectory crosses the site's plane within
    ``extent``, it is within the apex circle — whatever the approach. With
    ``far_slope >= 0``, ``f`` does not decrease with ℓ, so a lander above
    ``height + Δ`` meets no wall on the way in; with a negative one, a lander
    coming in low climbs a ramp of that slope.

    The region is not convex (the funnel's inside is cut out), so it is a union
    of ``sectors`` wedges, each the polytope ``{sector, h >= 0, h <= slope (d_k·x
    - ρ), h <= height + far_slope (d_k·x - ℓ_k), d_k·x <= extent}`` with ``d_k``
    the sector's mid direction, and the implied ``d_k·x >= ρ`` as a face of its
    own (its complement is the separating half-space of a consistent segment on
    the axis, at any height — the conic formulations' separators need it). As
    ``d_k·x <= ℓ`` each wedge lies inside the exact region, whose apex circle
    they widen to at most ``ρ / cos(π / sectors)``.

    Raises
    ------
    InvalidParameterError, DimensionError
        Non-positive sizes or slope, a ``far_slope`` not below ``slope``, fewer
        than 3 sectors, an ``extent`` inside the knee, or a site and normal that
        are not 3-D.
    """
    c = as_vector(site, "site")
    n = unit_vector(normal, "normal")
    if c.size != 3 or n.size != 3:
        raise DimensionError(f"glideslope_guard needs a 3-D site and normal, got {c.size}, "
                             f"{n.size}")
    rho = positive_float(apex_radius, "apex_radius")
    a1 = positive_float(slope, "slope")
    h_k = positive_float(height, "height")
    a2 = float(as_vector([far_slope], "far_slope")[0])
    if a2 >= a1:
        raise InvalidParameterError(f"far_slope ({far_slope}) must be below slope ({a1}): the "
                                    f"profile is steep near the site and flatter beyond the knee")
    k = positive_int(sectors, "sectors", minimum=3)
    ell_k = rho + h_k / a1
    R = positive_float(extent, "extent")
    if R <= ell_k:
        raise InvalidParameterError(f"extent ({R}) must reach beyond the knee at {ell_k:.1f} m")
    spare = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = spare - (spare @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    half = np.pi / k
    pieces = []
    for j in range(k):
        mid = 2 * half * j
        d = np.cos(mid) * e1 + np.sin(mid) * e2
        lo = np.cos(mid - half) * e1 + np.sin(mid - half) * e2
        hi = np.cos(mid + half) * e1 + np.sin(mid + half) * e2
        # inward normals of the sector's sides (through the axis)
        side_lo = np.cross(n, lo)
        side_hi = -np.cross(n, hi)
        pieces.append(Polytope([
            (side_lo, float(side_lo @ c)), (side_hi, float(side_hi @ c)),
            (n, float(n @ c)),                                  # h >= 0
            (d, float(d @ c + rho)),  # d·x >= rho (implied; its complement separates the axis)
            (a1 * d - n, float((a1 * d - n) @ c + a1 * rho)),   # h <= a1 (d·x - rho)
            (a2 * d - n, float((a2 * d - n) @ c + a2 * ell_k - h_k)),  # h <= height + ...
            (-d, float(-d @ c - R)),                            # d·x <= extent
        ], advisory=True))
    return Union(pieces)
