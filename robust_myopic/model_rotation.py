"""Model memory for a position pair whose derivative turns with a heading.

A vehicle's planar velocity is often known to be a *body-frame* velocity turned by its heading:
``ṗ = R(θ) h(u)`` with ``h`` affine in the input and independent of the state, and ``θ̇`` also
independent of the state (a unicycle's look-ahead point, a planar rigid body's point). The
plain window (:mod:`robust_myopic.model_memory`) treats the turning gain ``R(θ)`` as a learning
error that grows with the heading's change over the window; stated as side information
(:class:`~robust_myopic.side_information.SideInformation` ``rotation=(i, j, k)``), the window's
samples are turned back into the body frame instead, where every interval constrains the same
affine ``h``.

Interval ``l`` (input ``w_l`` for ``ε``) turns the heading linearly, so with
``m_l = (θ_l + θ_(l+1)) / 2`` and ``Δ_l = θ_(l+1) - θ_l`` the displacement is exactly

.. math::

    p_{l+1} - p_l = ε \\,\\mathrm{sinc}(Δ_l / 2)\\, R(m_l)\\, h(w_l).

The headings are known only to their sample intervals, so with the estimates ``m̂_l`` and
``ŝ_l = sinc(Δ̂_l / 2)`` the constraint
``|[R(-m̂_l)(p_(l+1) - p_l)]_c / ŝ_l - ε h_c(w_l)| <= (δ_l / ŝ_l + γ_l) D_l`` holds for both
body components ``c``, where ``δ_l`` bounds ``|m_l - m̂_l|``, ``γ_l`` bounds
``|1/ŝ_l - 1/sinc(Δ_l / 2)|`` over the heading intervals and ``D_l`` is the largest
displacement the position intervals allow (``‖R(a) - R(b)‖ <= |a - b|``); with headings known
exactly the constraint is the equality. One linear program over ``(h, p_0 … p_N)`` then
gives the exact ranges of the world-frame rates ``[R(θ̂_N) h(w_j)]_i`` at this cycle's probes,
padded by ``r_N ‖h(w_j)‖`` for the latest heading's radius ``r_N`` (``‖h‖`` bounded by the
ranges themselves: a rotation keeps the norm), and of the latest position.
Derivation and measurements: ``formulations/memory.md``, "A pair that rotates with a heading".
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from ._validate import FloatArray

__all__ = ["RotatingRanges", "rotating_ranges"]

#: Padding of every LP range (relative to its scale): HiGHS' feasibility tolerance is 1e-7.
_PAD = 1e-7

#: ``(rate_lower, rate_upper, latest_lower, latest_upper)`` of the pair: ``(m + 1, 2)`` and
#: ``(2,)``, or a status string (``"empty"``, ``"unbounded"``).
RotatingRanges = tuple[FloatArray, FloatArray, FloatArray, FloatArray] | str


def _rot_inv_rows(m: FloatArray) -> FloatArray:
    """Rows of ``R(-m)`` per angle: shape ``(len(m), 2, 2)``."""
    c, s = np.cos(m), np.sin(m)
    return np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], axis=-2)


def _interval_slack(mid: FloatArray, rad: FloatArray, pos: list[int], k: int
                    ) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """Per interval: the heading mid-points ``m̂``, ``1 / ŝ`` and the constraint's slack
    ``(δ / ŝ + γ) D`` (None when a heading may turn by ``2π`` in one interval)."""
    th, rth = mid[:, k], rad[:, k]
    m_hat = 0.5 * (th[1:] + th[:-1])
    delta = 0.5 * (rth[1:] + rth[:-1])
    turn_hat = np.abs(np.diff(th))
    turn = turn_hat + rth[1:] + rth[:-1]
    if np.any(turn >= 2.0 * np.pi) or not np.all(np.isfinite(turn)):
        return None
    # sinc(Δ/2) (numpy's sinc(x) is sin(πx)/(πx)) at the estimate and over the turn's range
    inv_hat = 1.0 / np.sinc(turn_hat / (2.0 * np.pi))
    inv_lo = 1.0 / np.sinc(np.maximum(turn_hat - rth[1:] - rth[:-1], 0.0) / (2.0 * np.pi))
    inv_hi = 1.0 / np.sinc(turn / (2.0 * np.pi))
    disp = np.linalg.norm(np.abs(np.diff(mid[:, pos], axis=0)) + rad[1:, pos]
                          + rad[:-1, pos], axis=1)
    slack = (delta * inv_hat + np.maximum(inv_hi - inv_hat, inv_hat - inv_lo)) * disp
    return m_hat, inv_hat, slack


def _polytope(w: FloatArray, eps: float, m_hat: FloatArray, inv_hat: FloatArray,
              slack: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``A_ub x <= b_ub`` over ``x = (a_0, a_1, B_0, B_1, p_0 … p_N)``: both body components
    of every interval's constraint, both signs."""
    N, m = w.shape
    nh = 2 * (1 + m)
    rows = _rot_inv_rows(m_hat) * inv_hat[:, None, None]  # R(-m̂) / sinc(Δ̂ / 2)
    A = np.zeros((2 * N, nh + 2 * (N + 1)))
    for c in range(2):
        r = np.arange(N) * 2 + c
        # -ε h_c(w_l): h_c = a_c + B_c · w, parameters [a_0, a_1, B_0 (m), B_1 (m)]
        A[r, c] = -eps
        A[r, 2 + c * m: 2 + (c + 1) * m] = -eps * w
        for d in range(2):  # + [R(-m̂)]_{c d} (p_{l+1, d} - p_{l, d})
            A[r, nh + 2 * (np.arange(N) + 1) + d] += rows[:, c, d]
            A[r, nh + 2 * np.arange(N) + d] -= rows[:, c, d]
    return np.vstack([A, -A]), np.concatenate([np.repeat(slack, 2), np.repeat(slack, 2)])


def _objectives(probes: FloatArray, theta: float, m: int, N: int) -> list[FloatArray]:
    """Both bounds of ``[R(θ̂_N) h(w_j)]_i`` at every probe and of the latest position."""
    nh = 2 * (1 + m)
    nv = nh + 2 * (N + 1)
    world = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    objectives = []
    for wj in np.asarray(probes, dtype=float):
        h_of = np.zeros((2, nv))  # h_c(w_j) as linear forms
        for c in range(2):
            h_of[c, c] = 1.0
            h_of[c, 2 + c * m: 2 + (c + 1) * m] = wj
        for form in world @ h_of:
            objectives += [form, -form]
    for p in range(2):
        latest = np.zeros(nv)
        latest[nh + 2 * N + p] = 1.0
        objectives += [latest, -latest]
    return objectives


def rotating_ranges(inputs: FloatArray, lower: FloatArray, upper: FloatArray, eps: float,
                    rotation: tuple[int, int, int], probes: FloatArray) -> RotatingRanges:
    """Ranges of the pair's world-frame rates at ``probes`` and of its latest position.

    Parameters
    ----------
    inputs : ndarray, shape (N, m)
        The window's interval inputs, oldest first.
    lower, upper : ndarray, shape (N + 1, n)
        Bounds of the window's true samples (:func:`~robust_myopic.model_memory.
        window_samples`).
    eps : float
    rotation : (int, int, int)
        The position pair ``(i, j)`` and the heading ``k``.
    probes : ndarray, shape (m + 1, m)
        This cycle's probe inputs.

    Returns
    -------
    RotatingRanges
        ``"unbounded"`` when an interval's heading change may reach ``2π`` (no ``sinc`` bound),
        ``"empty"`` when no body-frame model fits the window (an assumption is false).
    """
    i, j, k = rotation
    w = np.asarray(inputs, dtype=float)
    N, m = w.shape
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
    pos = [i, j]
    per_interval = _interval_slack(mid, rad, pos, k)
    if per_interval is None:
        return "unbounded"
    A_ub, b_ub = _polytope(w, eps, *per_interval)
    nv = A_ub.shape[1]
    bounds = [(None, None)] * (2 * (1 + m)) + [
        (float(lo[s, p]), float(hi[s, p])) for s in range(N + 1) for p in pos]
    objectives = _objectives(probes, float(mid[-1, k]), m, N)
    n_obj = len(objectives)
    res = linprog(np.concatenate(objectives), A_ub=sparse.block_diag([A_ub] * n_obj, "csr"),
                  b_ub=np.tile(b_ub, n_obj), bounds=bounds * n_obj, method="highs")
    if res.status != 0:
        return "empty"
    values = np.array([float(objectives[q] @ res.x[q * nv:(q + 1) * nv])
                       for q in range(n_obj)])
    per_probe = values[:-4].reshape(len(probes), 2, 2)  # (probe, component, min / -max)
    # ‖h(w_j)‖ = ‖R(θ̂_N) h(w_j)‖ is at most the norm of the ranges' largest magnitudes, and
    # ‖R(θ_N) - R(θ̂_N)‖ <= r_N
    world_max = np.maximum(np.abs(per_probe[:, :, 0]), np.abs(per_probe[:, :, 1]))
    scale = 1.0 + world_max.max(axis=1)
    pad = float(rad[-1, k]) * np.linalg.norm(world_max, axis=1) + _PAD * scale * (1.0 + 1.0 / eps)
    rate_lo = per_probe[:, :, 0] - pad[:, None]
    rate_hi = -per_probe[:, :, 1] + pad[:, None]
    last = values[-4:].reshape(2, 2)
    pscale = 1.0 + float(np.max(np.abs(np.concatenate([lo[:, pos], hi[:, pos]]))))
    latest_lo = np.maximum(last[:, 0] - _PAD * pscale, lo[-1, pos])
    latest_hi = np.minimum(-last[:, 1] + _PAD * pscale, hi[-1, pos])
    return rate_lo, rate_hi, latest_lo, np.maximum(latest_hi, latest_lo)
