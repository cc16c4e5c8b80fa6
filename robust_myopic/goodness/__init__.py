"""The goodness function G: composable real-valued terms plus hard constraints.

``G(u) = Σ_terms term(p_term(u))`` if no hard constraint is violated, else
``-inf``. Terms:

* :class:`TargetDistance` ``-w ‖p - r_f‖²``,
* :class:`ObstacleRepulsion` ``-τ / ‖p - r_B‖²``,

each evaluated at the point predicted at its own look-ahead time (default the
goodness horizon) with the base input held constant.

Hard constraints (``G = -inf``) are checked at *check points*:

* ``constraint="point"`` — option (i) of the paper: the predicted point at the
  horizon must be outside the obstacle;
* ``constraint="tube"`` — option (ii): the constant-input predicted path on
  ``[0, horizon]`` (sampled) must stay outside the obstacle inflated by a
  radius growing with a user bound on the derivative error
  (``½ bound τ²`` for the mechanical predictor, ``bound τ`` for first-order);
* ``path_check=True`` (default, not in the paper) — the path that will really
  be flown next cycle, the probe sequence ``u + Δu^j`` each for ``eps``, sampled
  ``path_samples`` times per probe interval. The paper checks only the point.
* ``continuation=T`` (default 0, not in the paper) — extend the flown-path
  check by ``T`` seconds with the base input held constant, at the same
  sampling. This is a viability heuristic: a decision whose path ends the
  cycle heading into the obstacle faster than the inputs can turn it is
  rejected one cycle early, so the next cycle still has an admissible input.

Every check uses the obstacle inflated by ``margin`` (plus the tube radius).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_vector, check_options, positive_float, positive_int
from ..errors import DimensionError, InvalidParameterError
from ..obstacles import Obstacle
from ..prediction import Predictor, Schedule
from ..probing import ProbeDesign

__all__ = [
    "CheckSpec",
    "Goodness",
    "LandingTerm",
    "MapSurface",
    "ObstacleRepulsion",
    "TargetDistance",
    "Term",
]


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


class MapSurface(Protocol):
    """A surface of the map the controller may use (e.g. a shape model's mesh)."""

    def first_intersection(
        self, start: FloatArray, end: FloatArray
    ) -> tuple[int | None, float, FloatArray | None]:
        """First segment crossing: (index, parameter in [0, 1], point) or (None, nan, None)."""
        ...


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
    """

    target: FloatArray
    normal: FloatArray
    t_max: float
    t_min: float = 1.0
    weight: float = 1.0
    effort: float = 0.5
    surface: MapSurface | None = None

    def __init__(
        self, target: ArrayLike, normal: ArrayLike, t_max: float, t_min: float = 1.0,
        weight: float = 1.0, effort: float = 0.5, surface: MapSurface | None = None,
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

    #: Concave in the point (at a fixed time).
    concave = True
    time = None

    def value(self, points: FloatArray) -> FloatArray:
        """Term value at ``points``."""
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
        t_ref = self._reference_time(p0, p1, p2)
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

    def _reference_time(self, p0: FloatArray, p1: FloatArray, p2: FloatArray) -> float:
        """Surface crossing of the reference path, or its closest approach on [t_min, t_max]."""
        c0 = p0
        c2 = 0.5 * (p2 - 2.0 * p1 + p0)
        c1 = p1 - p0 - c2
        if self.surface is not None:
            s = np.linspace(0.0, self.t_max, 241)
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

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "landing", "target": self.target.tolist(),
                "normal": self.normal.tolist(), "t_max": self.t_max, "t_min": self.t_min,
                "weight": self.weight, "t_go": "map" if self.surface is not None else "plane"}


Term = TargetDistance | ObstacleRepulsion | LandingTerm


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


_GOODNESS_OPTIONS = (
    "constraint", "path_check", "path_samples", "continuation", "margin", "tube_bound",
    "tube_samples",
)


class Goodness:
    """Goodness function: terms, obstacle and the hard-constraint policy.

    Parameters
    ----------
    terms : sequence of Term
        Real-valued terms (at least one).
    horizon : float
        Look-ahead time ``s`` (seconds) of the terms and of the option-(i) point.
    obstacle : Obstacle, optional
        Hard-constraint set B (``G = -inf`` if a check point may be inside).
    constraint : {"point", "tube", "none"}, optional
        Paper option (i) (default), option (ii), or no look-ahead check.
    path_check : bool, optional
        Also check the flown probe path of the next cycle (default True).
    path_samples : int, optional
        Samples per probe interval of the flown path (default 8).
    continuation : float, optional
        Seconds (>= 0) the flown-path check continues with the base input held
        constant after the probe sequence (default 0).
    margin : float, optional
        Inflation (>= 0) of the obstacle in every check (default 0).
    tube_bound : float, optional
        Bound on the derivative error for ``constraint="tube"``.
    tube_samples : int, optional
        Samples of the tube on ``(0, horizon]`` (default 16).
    """

    def __init__(
        self,
        terms: Sequence[Term],
        horizon: float,
        obstacle: Obstacle | None = None,
        *,
        constraint: Literal["point", "tube", "none"] = "point",
        path_check: bool = True,
        path_samples: int = 8,
        continuation: float = 0.0,
        margin: float = 0.0,
        tube_bound: float | None = None,
        tube_samples: int = 16,
    ) -> None:
        if not terms:
            raise InvalidParameterError("Goodness needs at least one term")
        for term in terms:
            if not isinstance(term, (TargetDistance, ObstacleRepulsion, LandingTerm)):
                raise InvalidParameterError(
                    "terms must be TargetDistance, ObstacleRepulsion or LandingTerm, got "
                    f"{type(term).__name__}"
                )
        dims = {t.center.size if isinstance(t, ObstacleRepulsion) else t.target.size
                for t in terms}
        if obstacle is not None:
            if not isinstance(obstacle, Obstacle):
                raise InvalidParameterError(
                    f"obstacle must be an Obstacle, got {type(obstacle).__name__}"
                )
            dims.add(obstacle.dim)
        if len(dims) != 1:
            raise DimensionError(f"terms and obstacle have different dimensions {sorted(dims)}")
        if constraint not in ("point", "tube", "none"):
            raise InvalidParameterError(
                f"constraint must be 'point', 'tube' or 'none', got {constraint!r}"
            )
        if constraint == "tube":
            if tube_bound is None:
                raise InvalidParameterError("constraint='tube' needs tube_bound (>= 0)")
            tube_bound = positive_float(tube_bound, "tube_bound", allow_zero=True)
        elif tube_bound is not None:
            raise InvalidParameterError("tube_bound is only used with constraint='tube'")
        self.terms: tuple[Term, ...] = tuple(terms)
        self.horizon = positive_float(horizon, "horizon")
        self.obstacle = obstacle
        self.constraint = constraint
        self.path_check = bool(path_check)
        self.path_samples = positive_int(path_samples, "path_samples")
        self.continuation = positive_float(continuation, "continuation", allow_zero=True)
        self.margin = positive_float(margin, "margin", allow_zero=True)
        self.tube_bound = tube_bound
        self.tube_samples = positive_int(tube_samples, "tube_samples")
        self.dim = dims.pop()

    @classmethod
    def from_options(
        cls, terms: Sequence[Term], horizon: float, obstacle: Obstacle | None,
        options: dict[str, object] | None,
    ) -> Goodness:
        """Build from an options mapping, rejecting unknown keys."""
        check_options(options, _GOODNESS_OPTIONS, "Goodness")
        return cls(terms, horizon, obstacle, **(options or {}))  # type: ignore[arg-type]

    @property
    def has_landing(self) -> bool:
        """True if a term's time depends on the decision (a :class:`LandingTerm`)."""
        return any(isinstance(t, LandingTerm) for t in self.terms)

    def term_times(
        self, path: Callable[[float], FloatArray] | None = None,
        reach: Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]] | None = None,
    ) -> FloatArray:
        """Look-ahead time of each term.

        ``path(s)`` is the nominal predicted position at look-ahead ``s`` under
        the reference input and ``reach(T, r)`` the smallest distance to ``r``
        admissible inputs achieve at times ``T`` with the norm of that input;
        they resolve :class:`LandingTerm` times.
        """
        times = []
        for t in self.terms:
            if isinstance(t, LandingTerm):
                if path is None:
                    raise InvalidParameterError("a LandingTerm needs the predicted path")
                target = t.target
                term_reach = None if reach is None else (lambda T, r=target: reach(T, r))
                times.append(t.resolve_time(path(0.0), path(1.0), path(2.0), term_reach))
            else:
                times.append(self.horizon if t.time is None else t.time)
        return np.array(times)

    def check_specs(self, predictor: Predictor, probes: ProbeDesign, eps: float) -> list[CheckSpec]:
        """The hard-constraint check points for one decision (empty without obstacle)."""
        if self.obstacle is None:
            return []
        m = probes.n_inputs
        specs: list[CheckSpec] = []
        if self.path_check:
            offsets = probes.offsets.copy()
            durations = np.full(probes.n_probes, float(eps))
            dt = float(eps) / self.path_samples
            total = probes.n_probes * float(eps) + self.continuation
            if self.continuation > 0:
                offsets = np.vstack([offsets, np.zeros(m)])
                durations = np.append(durations, self.continuation)
            k = int(np.ceil(total / dt - 1e-9))
            times = np.minimum(np.arange(1, k + 1) * dt, total)
            specs.append(
                CheckSpec("path", Schedule(offsets, durations), times, np.full(k, self.margin))
            )
        if self.constraint == "point":
            specs.append(
                CheckSpec("point", Schedule.constant(m, self.horizon), np.array([self.horizon]),
                          np.array([self.margin]))
            )
        elif self.constraint == "tube":
            times = np.linspace(0.0, self.horizon, self.tube_samples + 1)[1:]
            radius = self.margin + predictor.error_radius(times, float(self.tube_bound or 0.0))
            specs.append(CheckSpec("tube", Schedule.constant(m, self.horizon), times, radius))
        return specs

    def value(self, term_points: FloatArray) -> FloatArray:
        """Sum of the terms; ``term_points`` has the term index on axis -2."""
        total = np.zeros(term_points.shape[:-2])
        for k, term in enumerate(self.terms):
            total = total + term.value(term_points[..., k, :])
        return total

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {
            "terms": [t.to_dict() for t in self.terms],
            "horizon": self.horizon,
            "obstacle": None if self.obstacle is None else self.obstacle.to_dict(),
            "constraint": self.constraint,
            "path_check": self.path_check,
            "path_samples": self.path_samples,
            "continuation": self.continuation,
            "margin": self.margin,
            "tube_bound": self.tube_bound,
            "tube_samples": self.tube_samples,
        }
