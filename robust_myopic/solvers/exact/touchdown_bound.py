"""A certified bound of every consistent trajectory's own touchdown distance.

:func:`~robust_myopic.solvers.exact.touchdown.landing_worst_case` takes the
per-trajectory touchdown over the uncertainty set's vertices, an optimistic value.
:func:`touchdown_bound` is a proof the other way: an upper bound of every consistent
trajectory's touchdown distance at one input (a window holding every first crossing,
a Lipschitz bound of the distance over it, branch and bound over the uncertainty
box). Derivation, what is exact and what is conservative: ``formulations/landing.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from ..._validate import FloatArray
from ...errors import InvalidParameterError
from ...goodness import LandingTerm
from ...goodness.landing import TOUCHDOWN_SAMPLES
from ...problem import Problem
from .inner import InnerMinimizer
from .touchdown import touchdown_points

__all__ = ["TouchdownBound", "touchdown_bound"]

#: Cells of the look-ahead grid on ``[0, t_max]`` on which :func:`touchdown_bound` bounds the
#: height above the site's plane (a map surface uses the term's own polyline segments).
BOUND_CELLS = 2000
#: Sub-cells per segment of a map surface's polyline on which its crossing is bounded.
SUB_CELLS = 8
#: Points of the grid on which a map surface's crossing is bounded: the term's own polyline
#: (:data:`~robust_myopic.goodness.landing.TOUCHDOWN_SAMPLES`), each segment in ``SUB_CELLS``.
_MAP_GRID = (TOUCHDOWN_SAMPLES - 1) * SUB_CELLS + 1
#: Cells per sub-box of the grid on which the touchdown distance is bounded within its window.
FINE_CELLS = 64
#: Largest number of sub-boxes of the uncertainty set (box sets only).
SPLIT_BUDGET = 256
#: Stop splitting when the bound is within ``BOUND_TOL_M + BOUND_TOL_REL × lower`` of the
#: largest touchdown distance of the consistent trajectories evaluated (the sub-box centres).
BOUND_TOL_M = 0.05
BOUND_TOL_REL = 0.02
#: Sub-boxes split per round of the branch and bound.
SPLIT_ROUND = 16


@dataclass(frozen=True)
class TouchdownBound:
    """A certified bound of every consistent trajectory's own touchdown distance at one input.

    Attributes
    ----------
    error_m : float
        Upper bound of the touchdown distance from the site of every trajectory
        consistent with the observations (each its own predicted path and its
        own crossing, or its closest approach when it does not cross).
    value : float
        ``-w error_m²``: a certified lower bound of the landing term's
        per-trajectory worst value.
    lower_m : float
        Largest touchdown distance of the consistent trajectories evaluated (the
        sub-box centres): a lower bound of the true largest, so the true value
        lies in ``[lower_m, error_m]``.
    window_s : tuple of float
        An interval holding the touchdown time of every consistent trajectory
        that crosses (``(nan, nan)`` when none can cross within ``t_max``).
    all_cross : bool
        True when every consistent trajectory is proven to cross within the
        window (no closest-approach branch).
    boxes : int
        Sub-boxes of the uncertainty set in the final partition.
    """

    error_m: float
    value: float
    lower_m: float
    window_s: tuple[float, float]
    all_cross: bool
    boxes: int


class _Paths:
    """The consistent paths ``(a + A z) + (b + B z) s + (c + C z) s²`` of one landing term, for
    ``z`` in sub-boxes ``centre ± half`` (rows)."""

    def __init__(self, problem: Problem, term_index: int, u: FloatArray) -> None:
        path = problem.landing_paths[term_index]
        uu = np.asarray(u, dtype=float)[None]
        cen, gen = path.center(uu)[0], path.generators(uu)[0]  # (3, d), (3, d, K)
        c, C = 0.5 * (cen[2] - 2.0 * cen[1] + cen[0]), 0.5 * (gen[2] - 2.0 * gen[1] + gen[0])
        self.coef = (cen[0], cen[1] - cen[0] - c, c)
        self.gen = (gen[0], gen[1] - gen[0] - C, C)

    def centre(self, s: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Centre paths and their s-derivatives at times ``s`` ``(J, S)`` for centres ``z``
        ``(J, K)``: shapes ``(J, S, d)``."""
        a, b, c = self.coef
        A, B, C = self.gen
        t = s[..., None]
        Az, Bz, Cz = (z @ G.T for G in (A, B, C))  # (J, d)
        m = (a + Az)[:, None] + (b + Bz)[:, None] * t + (c + Cz)[:, None] * t * t
        return m, (b + Bz)[:, None] + 2.0 * (c + Cz)[:, None] * t

    def columns(self, s: FloatArray, half: FloatArray, direction: FloatArray | None = None
                ) -> tuple[FloatArray, FloatArray]:
        """``Σ_i half_i ‖M_i(s)‖`` and the same for ``M'(s)`` (``(J, S)``): upper bounds of
        ``max ‖M (z - centre)‖`` over a sub-box and of its s-derivative. With ``direction``
        ``n``: ``Σ_i half_i |n·M_i(s)|`` (exact) and its derivative bound."""
        A, B, C = self.gen
        if direction is not None:
            A, B, C = (direction @ G for G in (A, B, C))  # (K,)
            A, B, C = A[None], B[None], C[None]
        t = s[..., None, None]
        M = A + B * t + C * t * t  # (J, S, d, K)
        dM = B + 2.0 * C * t
        return (np.einsum("jsk,jk->js", np.linalg.norm(M, axis=-2), half),
                np.einsum("jsk,jk->js", np.linalg.norm(dM, axis=-2), half))


    def polyline_columns(self, coarse: FloatArray, seg: FloatArray, w: FloatArray,
                         half: FloatArray) -> FloatArray:
        """``Σ_i half_i ‖M_i‖`` of the generators interpolated linearly between the samples
        ``coarse`` (segment ``seg``, weight ``w``): ``(J, S)``."""
        A, B, C = self.gen
        t = coarse[:, None, None]
        M = A + B * t + C * t * t  # (S0, d, K)
        Mi = M[seg] * (1.0 - w)[:, None, None] + M[seg + 1] * w[:, None, None]
        return half @ np.linalg.norm(Mi, axis=1).T


#: A sub-box's parent window: first and last grid index, and its all-cross flag (per row).
_Span = tuple[np.ndarray, np.ndarray, np.ndarray]


def _signed_distance(surface: Any) -> Callable[[FloatArray], FloatArray] | None:
    """The map's signed distance (negative inside), or None if it offers none."""
    if hasattr(surface, "signed_distance"):
        return cast(Callable[[FloatArray], FloatArray], surface.signed_distance)
    if hasattr(surface, "contains") and hasattr(surface, "surface_distance"):
        def sd(points: FloatArray) -> FloatArray:
            dist = np.asarray(surface.surface_distance(points), dtype=float)
            return np.where(np.asarray(surface.contains(points), dtype=bool), -dist, dist)
        return sd
    return None


def _windows(paths: _Paths, term: LandingTerm, sd: Callable[[FloatArray], FloatArray] | None,
             z: FloatArray, half: FloatArray, span: _Span
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per sub-box: the grid indices ``(lo, hi)`` of a window holding every first crossing,
    whether any path may cross, whether all are proven to (inside the parent's ``span``:
    its index window and all-cross flag)."""
    J = z.shape[0]
    if sd is None:
        s = np.linspace(0.0, term.t_max, BOUND_CELLS + 1)
        grid = np.broadcast_to(s, (J, s.size))
        m, dm = paths.centre(grid, z)
        spread, dspread = paths.columns(grid, half, term.normal)
        h0 = (m - term.target) @ term.normal
        low, high = h0 - spread, h0 + spread
        slope = np.abs(dm @ term.normal) + dspread
        reach = (0.5 * (low[:, :-1] + low[:, 1:])
                 - 0.5 * np.maximum(slope[:, :-1], slope[:, 1:]) * np.diff(s))
    else:
        # the term's own polyline (touchdown_time: TOUCHDOWN_SAMPLES), on a grid SUB_CELLS times
        # finer (the polyline is linear between its samples: points and generators interpolated)
        coarse = np.linspace(0.0, term.t_max, TOUCHDOWN_SAMPLES)
        s = np.linspace(0.0, term.t_max, _MAP_GRID)
        seg = np.minimum(np.arange(s.size) // SUB_CELLS, TOUCHDOWN_SAMPLES - 2)
        w = (s - coarse[seg]) / (coarse[1] - coarse[0])
        mc, _ = paths.centre(np.broadcast_to(coarse, (J, coarse.size)), z)
        m = mc[:, seg] * (1.0 - w)[None, :, None] + mc[:, seg + 1] * w[None, :, None]
        radius = paths.polyline_columns(coarse, seg, w, half)
        k0, k1, _ = span
        cols = np.arange(s.size)
        need = (cols >= k0[:, None]) & (cols <= k1[:, None])
        need[:, 0] = True
        jj, kk = np.nonzero(need)
        dist = np.full((J, s.size), np.inf)
        dist[jj, kk] = sd(m[jj, kk])
        low, high = dist - radius, dist + radius
        step = np.linalg.norm(np.diff(m, axis=1), axis=2)
        with np.errstate(invalid="ignore"):
            reach = 0.5 * (dist[:, :-1] + dist[:, 1:] - step) - np.maximum(radius[:, :-1],
                                                                            radius[:, 1:])
        reach = np.where(np.isfinite(reach), reach, np.inf)
    k0, k1, parent_all = span
    cols = np.arange(s.size - 1)
    reach = np.where((cols >= k0[:, None]) & (cols < np.maximum(k1, k0 + 1)[:, None]), reach,
                     np.inf)
    touch = np.isfinite(reach) & (reach <= 0.0)
    any_touch = touch.any(axis=1)
    lo = np.where(any_touch, np.argmax(touch, axis=1), k0)
    clear = low[:, 0] > 0.0
    cols = np.arange(s.size)
    below = (high < 0.0) & (cols >= lo[:, None]) & (cols <= k1[:, None]) & clear[:, None]
    found = below.any(axis=1)
    hi = np.where(found, np.argmax(below, axis=1), k1)
    all_cross = (found | parent_all) & any_touch  # no touching cell: no proof of a crossing
    return lo, np.maximum(hi, lo), np.asarray(any_touch), np.asarray(all_cross)


#: Per sub-box (rows): the bound, the window's first and last grid index, whether any path
#: may cross and whether all are proven to.
_Bounds = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _box_bounds(paths: _Paths, term: LandingTerm, sd: Callable[[FloatArray], FloatArray] | None,
                s_grid: FloatArray, late: FloatArray, z: FloatArray, half: FloatArray,
                span: _Span) -> _Bounds:
    """Bounds, windows (lo, hi indices), any-touch and all-cross flags of sub-boxes."""
    lo, hi, any_touch, all_cross = _windows(paths, term, sd, z, half, span)
    a_s, b_s = s_grid[lo], s_grid[hi]
    fine = a_s[:, None] + (b_s - a_s)[:, None] * np.linspace(0.0, 1.0, FINE_CELLS + 1)
    m, dm = paths.centre(fine, z)
    extra, dextra = paths.columns(fine, half)
    err = np.linalg.norm(m - term.target, axis=2) + extra
    lip = np.linalg.norm(dm, axis=2) + dextra
    cells = (0.5 * (err[:, :-1] + err[:, 1:])
             + 0.5 * np.maximum(lip[:, :-1], lip[:, 1:]) * np.diff(fine, axis=1))
    bound = np.where(any_touch, np.maximum(cells.max(axis=1), err.max(axis=1)), 0.0)
    if not all_cross.all():  # closest approach: at most the bound at any one time
        grid = np.broadcast_to(late, (z.shape[0], late.size))
        mc, _ = paths.centre(grid, z)
        ex, _ = paths.columns(grid, half)
        closest = (np.linalg.norm(mc - term.target, axis=2) + ex).min(axis=1)
        bound = np.where(all_cross, bound, np.maximum(bound, closest))
    return bound, lo, hi, any_touch, all_cross


def _touchdown_distance(problem: Problem, term_index: int, term: LandingTerm, u: FloatArray,
                        z: FloatArray) -> float:
    """Largest touchdown distance of the consistent trajectories at perturbations ``z`` (rows)."""
    pts, _ = touchdown_points(problem, term_index, u, z)
    return float(np.linalg.norm(pts - term.target, axis=1).max())


def _halve(paths: _Paths, z: FloatArray, half: FloatArray, bounds: _Bounds, pick: np.ndarray,
           n_grid: int) -> tuple[FloatArray, FloatArray, _Span]:
    """The picked sub-boxes halved on their most influential axis: centres, half-widths, spans."""
    _, lo, hi, any_touch, all_cross = bounds
    weight = half[pick] * np.linalg.norm(paths.gen[0], axis=0)[None]
    axis = np.argmax(weight + 1e-12 * half[pick], axis=1)
    rows = np.arange(pick.size)
    hs = half[pick].copy()
    hs[rows, axis] *= 0.5
    z_lo, z_hi = z[pick].copy(), z[pick].copy()
    z_lo[rows, axis] -= hs[rows, axis]
    z_hi[rows, axis] += hs[rows, axis]
    cz, ch = np.vstack([z_lo, z_hi]), np.vstack([hs, hs])
    k_lo = np.where(any_touch[pick], lo[pick], 0)
    k_hi = np.where(any_touch[pick], hi[pick], n_grid - 1)
    cspan = (np.tile(k_lo, 2), np.tile(k_hi, 2), np.tile(all_cross[pick], 2))
    return cz, ch, cspan


def _branch_and_bound(problem: Problem, paths: _Paths,
                      evaluate: Callable[[FloatArray, FloatArray, _Span], _Bounds],
                      distance: Callable[[FloatArray], float], n_grid: int, budget: int
                      ) -> tuple[_Bounds, float]:
    """Branch and bound (box sets): the final sub-boxes' bounds and the lower bound ``lower_m``."""
    K = problem.n_uncertain
    splittable = problem.is_box
    z, half = np.zeros((1, K)), np.ones((1, K))
    span = (np.zeros(1, dtype=int), np.full(1, n_grid - 1), np.zeros(1, dtype=bool))
    bound, lo, hi, any_touch, all_cross = evaluate(z, half, span)
    probe = [np.zeros((1, K))]
    if splittable:
        inner = InnerMinimizer(problem, vertex_cap=16, seed=0)
        probe.append(inner.candidates)
    lower = distance(np.vstack(probe))
    while splittable and z.shape[0] < budget:
        tol = BOUND_TOL_M + BOUND_TOL_REL * lower
        open_ = np.flatnonzero(bound > lower + tol)
        if open_.size == 0:
            break
        pick = open_[np.argsort(-bound[open_])][: min(SPLIT_ROUND, budget - z.shape[0])]
        cz, ch, cspan = _halve(paths, z, half, (bound, lo, hi, any_touch, all_cross), pick,
                               n_grid)
        cb, clo, chi, ct, ca = evaluate(cz, ch, cspan)
        keep = np.setdiff1d(np.arange(z.shape[0]), pick)
        z, half = np.vstack([z[keep], cz]), np.vstack([half[keep], ch])
        bound = np.concatenate([bound[keep], cb])
        lo, hi = np.concatenate([lo[keep], clo]), np.concatenate([hi[keep], chi])
        any_touch = np.concatenate([any_touch[keep], ct])
        all_cross = np.concatenate([all_cross[keep], ca])
        top = np.argsort(-cb)[:SPLIT_ROUND // 4 + 1]  # consistent trajectories: the centres
        lower = max(lower, distance(cz[top]))
    return (bound, lo, hi, any_touch, all_cross), lower


def _result(term: LandingTerm, s_grid: FloatArray, bounds: _Bounds, lower: float
            ) -> TouchdownBound:
    """The bound of the final partition: its largest sub-box bound, the union of its windows."""
    bound, lo, hi, any_touch, all_cross = bounds
    final = [(float(bound[j]),
              (float(s_grid[lo[j]]), float(s_grid[hi[j]])) if any_touch[j]
              else (float("nan"), float("nan")), bool(all_cross[j]))
             for j in range(bound.shape[0])]
    error = max(b for b, _, _ in final)
    windows = [w for _, w, _ in final if np.isfinite(w[0])]
    window = ((min(w[0] for w in windows), max(w[1] for w in windows)) if windows
              else (float("nan"), float("nan")))
    return TouchdownBound(error, -term.weight * error**2, lower, window,
                          all(c for _, _, c in final), len(final))


def touchdown_bound(problem: Problem, u: ArrayLike, term_index: int | None = None,
                    budget: int = SPLIT_BUDGET) -> TouchdownBound | None:
    """A certified upper bound of every consistent trajectory's touchdown distance at ``u``.

    The consistent paths are ``p(s, z) = m(s) + M(s) z`` (``m``, ``M`` quadratic
    in the look-ahead time ``s``, ``z`` in the uncertainty set). On a sub-box
    of the set (centre ``z_c``, half-widths ``r``) the bound has two parts,
    each a proof rather than a sample:

    * **when** — a window ``[s_lo, s_hi]`` holding every consistent path's
      first crossing. With the local plane the height ``h = n·(p - r_f)`` is
      affine in ``z``: its range over the sub-box at a time is exact
      (``h(z_c) ± Σ r_i |n·M_i|``), and between grid times it moves by at most
      the largest ``|∂h/∂s|`` (convex in ``s``: its cell maximum is at a cell
      end). With a map surface, the term's own polyline of
      :data:`~robust_myopic.goodness.landing.TOUCHDOWN_SAMPLES` samples is bounded
      through the signed distance of the centre path's vertices (1-Lipschitz
      along each segment) minus ``Σ r_i ‖M_i‖``. ``s_lo`` starts the first cell
      where a consistent path may reach the surface; ``s_hi`` is the first grid
      time where every consistent point is below it (a proof only when every
      consistent current position is above).
    * **where** — ``‖p(s, z) - r_f‖ ≤ ‖m(s) + M(s) z_c - r_f‖ + Σ r_i ‖M_i(s)‖``,
      maximised over the window with a Lipschitz term per cell. A path that may
      not cross is scored at its closest approach on ``[t_min, t_max]``, at
      most the bound at any one time there (the smallest over a grid).

    Branch and bound: for a box set the sub-box whose bound is largest is
    split in two along its most influential axis until the bound is within
    ``BOUND_TOL_M + BOUND_TOL_REL × lower_m`` of the largest touchdown distance
    of the sub-box centres (consistent trajectories, evaluated exactly), or
    ``budget`` sub-boxes. Ellipsoidal blocks are bounded through their
    bounding box, without splitting. Returns None when the term's map surface
    offers no signed distance. For a nominal problem: the nominal touchdown,
    exactly.
    """
    if term_index is None:
        term_index = next(iter(problem.landing_paths))
    term = problem.goodness.terms[term_index]
    if not isinstance(term, LandingTerm):
        raise InvalidParameterError(f"term_index {term_index} is not a LandingTerm; give the "
                                    f"index of one of {sorted(problem.landing_paths)}")
    if int(budget) < 1:
        raise InvalidParameterError(f"budget must be at least 1 sub-box, got {budget}")
    uu = np.asarray(u, dtype=float)
    if problem.n_uncertain == 0:
        p, t = touchdown_points(problem, term_index, uu, np.zeros((1, 0)))
        err = float(np.linalg.norm(p[0] - term.target))
        return TouchdownBound(err, -term.weight * err**2, err, (float(t[0]), float(t[0])),
                              True, 1)
    sd = None
    if term.surface is not None:
        sd = _signed_distance(term.surface)
        if sd is None:
            return None
    paths = _Paths(problem, term_index, uu)
    n_grid = _MAP_GRID if sd is not None else BOUND_CELLS + 1
    s_grid = np.linspace(0.0, term.t_max, n_grid)
    late = np.linspace(term.t_min, term.t_max, 401)
    evaluate = partial(_box_bounds, paths, term, sd, s_grid, late)
    distance = partial(_touchdown_distance, problem, term_index, term, uu)
    bounds, lower = _branch_and_bound(problem, paths, evaluate, distance, n_grid, budget)
    return _result(term, s_grid, bounds, lower)
