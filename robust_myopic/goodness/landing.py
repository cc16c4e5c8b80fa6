"""The landing term: the landing error at the predicted touchdown time, and the map surface."""

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_vector, positive_float
from ..errors import InvalidParameterError
from ..geometry import Surface

__all__ = ["TOUCHDOWN_SAMPLES", "LandingTerm", "MapSurface", "outward_axis"]

#: Samples on ``[0, t_max]`` of the predicted path whose polyline
#: :meth:`LandingTerm.touchdown_time` crosses with a map surface.
#: :func:`~robust_myopic.solvers.exact.touchdown_bound.touchdown_bound` bounds the crossing
#: of this same polyline, so its bound is sound only while both use this one count.
TOUCHDOWN_SAMPLES = 241


#: The map surface the landing term may use (a :class:`~robust_myopic.geometry.Surface`).
MapSurface = Surface


def outward_axis(axis: ArrayLike, normal: FloatArray) -> FloatArray:
    """``axis`` as a unit vector signed to point out of the plane of unit ``normal``.

    Raises
    ------
    InvalidParameterError
        A zero axis, or one in the plane (the oblique landing frame needs an axis that
        crosses it).
    """
    w = as_vector(axis, "axis", normal.size)
    w_norm = float(np.linalg.norm(w))
    if w_norm == 0.0:
        raise InvalidParameterError("axis must be a non-zero vector (or None)")
    w = w / w_norm
    along = float(w @ normal)
    if abs(along) < 1e-6:
        raise InvalidParameterError(
            "axis lies in the site's plane: the oblique landing frame needs an axis "
            "that crosses it; give axis=None for the Euclidean error")
    return w if along > 0 else -w


def _oblique_metric(n: FloatArray, w: FloatArray | None) -> FloatArray:
    """The matrix of :attr:`LandingTerm.metric` (the identity without an axis)."""
    if w is None:
        return np.eye(n.size)
    basis = np.linalg.svd(np.eye(n.size) - np.outer(n, n))[0][:, : n.size - 1]
    along = float(n @ w)
    oblique = np.eye(n.size) - np.outer(w, n) / along
    return np.vstack([basis.T @ oblique, n[None, :] / along])


@dataclass(frozen=True, eq=False)
class LandingTerm:
    """Landing error ``-w ‖p(t_go) - r_f‖²`` at the predicted touchdown time (paper eq. "defgood").

    ``t_go`` is the first time the predicted path (base input held) crosses the
    local surface plane ``n·(p - r_f) = 0`` at the landing site, coming from
    above — or, with a ``surface`` (the map), the first crossing of that
    surface. If it does not cross within ``t_max`` the term uses the time of
    closest approach to ``r_f`` on ``[t_min, t_max]`` (the paper's
    ``t_go > t_max`` branch; ``t_min > 0`` keeps the term dependent on the
    input — at ``s = 0`` the predicted point is the current position). With the
    reachability callback of :func:`~robust_myopic.problem.build_problem` the
    landing time follows :meth:`resolve_time`. The time is resolved per
    decision at the reference input and held fixed while solving; the
    controller re-solves with it resolved again at the solution
    (``horizon_passes``).

    Parameters
    ----------
    target : array_like
        Landing site ``r_f``.
    normal : array_like
        Outward normal of the local surface plane at ``r_f`` (from the map).
    t_max : float
        Longest predicted flight time considered (s).
    t_min : float, optional
        Earliest time of the closest-approach branch (s, default 1).
    weight : float, optional
    effort : float, optional
        Largest input, as a fraction of the bound, of the landing schedule
        (default 0.5; see :meth:`resolve_time`).
    surface : MapSurface, optional
        The map: if given, ``t_go`` is the first crossing of the predicted path
        with this surface (e.g. the shape model's mesh) instead of the local
        plane; ``normal`` is then only used to orient the plane fallback.
    axis : array_like, optional
        The direction the consistent trajectories differ along (the axis of the
        observation error). If given, the landing error is measured in the oblique
        frame of the site's plane and this axis: ``d = p - r_f = α w + q`` with
        ``q`` in the plane, and the term is ``-w (‖q‖² + α²)`` — ``q`` is where the
        line through ``p`` along the axis meets the plane, which a shift along the
        axis does not move, and ``α`` the distance along the axis
        (:attr:`metric`; ``formulations/landing.md``). With the axis along the
        normal this is the Euclidean distance. Default None: Euclidean.

    Raises
    ------
    InvalidParameterError
        A zero normal or axis, an axis in the site's plane, non-positive times or
        weights, or ``t_min >= t_max``.
    """

    target: FloatArray
    normal: FloatArray
    t_max: float
    t_min: float = 1.0
    weight: float = 1.0
    effort: float = 0.5
    surface: MapSurface | None = None
    axis: FloatArray | None = None
    _metric: FloatArray = field(init=False, repr=False)

    def __init__(
        self, target: ArrayLike, normal: ArrayLike, t_max: float, t_min: float = 1.0,
        weight: float = 1.0, effort: float = 0.5, surface: MapSurface | None = None,
        axis: ArrayLike | None = None,
    ) -> None:
        tgt = as_vector(target, "target")
        n = as_vector(normal, "normal", tgt.size)
        norm = float(np.linalg.norm(n))
        if norm == 0.0:
            raise InvalidParameterError("normal must be a non-zero vector")
        object.__setattr__(self, "target", tgt)
        object.__setattr__(self, "normal", n / norm)
        object.__setattr__(self, "t_max", positive_float(t_max, "t_max"))
        object.__setattr__(self, "t_min", positive_float(t_min, "t_min"))
        if self.t_min >= self.t_max:
            raise InvalidParameterError(f"t_min ({self.t_min}) must be below t_max ({self.t_max})")
        object.__setattr__(self, "weight", positive_float(weight, "weight"))
        object.__setattr__(self, "surface", surface)
        object.__setattr__(self, "effort", positive_float(effort, "effort"))
        if axis is not None:
            object.__setattr__(self, "axis", outward_axis(axis, self.normal))
        object.__setattr__(self, "_metric", _oblique_metric(self.normal, self.axis))

    @property
    def metric(self) -> FloatArray:
        """``M`` with ``‖M (p - r_f)‖² = ‖q‖² + α²`` for ``p - r_f = α w + q`` (``q`` in the plane).

        Rows: an orthonormal basis of the plane applied to the oblique projection
        ``q = (I - w nᵀ / (nᵀ w)) d``, then ``α = nᵀ d / (nᵀ w)``. The identity without an
        axis; an orthogonal matrix when the axis is the normal.
        """
        return self._metric

    #: Concave in the point (at a fixed time).
    concave = True
    time = None

    def value(self, points: FloatArray) -> FloatArray:
        """Term value at ``points`` (the term's points of a problem: with an axis, already in
        the oblique frame, ``r_f + M (p - r_f)``; see :meth:`frame_points`)."""
        diff = points - self.target
        return -self.weight * np.einsum("...i,...i->...", diff, diff)

    def resolve_time(
        self, p0: FloatArray, p1: FloatArray, p2: FloatArray,
        reach: Callable[[FloatArray], tuple[FloatArray, FloatArray]] | None = None,
    ) -> float:
        """The landing time for the quadratic path through ``p(0), p(1), p(2)``.

        Both predictors give paths of degree <= 2 in the look-ahead time under a
        constant input, so three samples determine the reference path exactly;
        its surface crossing (or closest approach) is ``t_ref``, used when
        ``reach`` is not given. ``reach(T) = (distance, effort)`` gives the
        smallest distance to ``r_f`` admissible inputs achieve at times ``T``
        and the input's size as a fraction of the input bound (∞-norm). Then the
        landing time is the *earliest* of 48 candidates on ``[t_min, t_max]``
        that reaches ``r_f`` (within 1 mm of the best) with effort at most
        ``effort``; if none does, the least-effort one. Under constant-input
        predictions this schedule is consistent from cycle to cycle (the same
        parabola meets it) and never demands more than the inputs can give; a
        fixed landing time the inputs cannot meet would make every decision
        saturate.
        """
        t_ref = self.touchdown_time(p0, p1, p2)
        if reach is None:
            return t_ref
        times = np.geomspace(self.t_min, self.t_max, 48)
        dist, effort = (np.asarray(v, dtype=float) for v in reach(times))
        ok = dist <= dist.min() + 1e-3
        gentle = np.flatnonzero(ok & (effort <= self.effort))
        if gentle.size:
            return float(times[gentle[0]])
        cand = np.flatnonzero(ok)
        return float(times[cand[np.argmin(effort[cand])]])

    def touchdown_time(self, p0: FloatArray, p1: FloatArray, p2: FloatArray) -> float:
        """Touchdown time of the quadratic path through ``p(0), p(1), p(2)``.

        The first descending crossing of the map surface (if the term has one)
        or of the local plane at the site within ``t_max``; where the path does
        not cross, its closest approach to the site on ``[t_min, t_max]``.
        """
        c0 = p0
        c2 = 0.5 * (p2 - 2.0 * p1 + p0)
        c1 = p1 - p0 - c2
        if self.surface is not None:
            s = np.linspace(0.0, self.t_max, TOUCHDOWN_SAMPLES)
            path = c0 + c1 * s[:, None] + c2 * (s * s)[:, None]
            index, frac, _ = self.surface.first_intersection(path[:-1], path[1:])
            if index is not None:
                return max(float(s[index] + frac * (s[1] - s[0])), 1e-3)
            return self._closest_time(c0, c1, c2)
        n = self.normal
        roots = np.roots([float(n @ c2), float(n @ c1), float(n @ (c0 - self.target))])
        real = [float(r.real) for r in roots if abs(r.imag) < 1e-12 and 1e-9 < r.real]
        crossing = [r for r in sorted(real) if r <= self.t_max
                    and float(n @ (2 * c2 * r + c1)) <= 0.0]
        if crossing:
            return crossing[0]
        return self._closest_time(c0, c1, c2)

    def _closest_time(self, c0: FloatArray, c1: FloatArray, c2: FloatArray) -> float:
        """Closest approach to r_f on [t_min, t_max]: roots of d/ds ‖p(s) - r_f‖² (a cubic)."""
        d0 = c0 - self.target
        cubic = [2 * float(c2 @ c2), 3 * float(c1 @ c2), float(c1 @ c1) + 2 * float(d0 @ c2),
                 float(d0 @ c1)]
        cands = [self.t_min, self.t_max] + [
            float(r.real) for r in np.roots(cubic)
            if abs(r.imag) < 1e-9 and self.t_min < r.real < self.t_max
        ]
        dist = [float(np.sum((c0 + c1 * s + c2 * s * s - self.target) ** 2)) for s in cands]
        return cands[int(np.argmin(dist))]

    def frame_points(self, positions: FloatArray) -> FloatArray:
        """Positions ``(..., dim)`` as the term's points, ``r_f + M (p - r_f)``."""
        return self.target + (np.asarray(positions, dtype=float) - self.target) @ self.metric.T

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "landing", "target": self.target.tolist(),
                "normal": self.normal.tolist(), "t_max": self.t_max, "t_min": self.t_min,
                "weight": self.weight, "t_go": "map" if self.surface is not None else "plane",
                "axis": None if self.axis is None else self.axis.tolist()}
