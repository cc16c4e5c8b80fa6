"""The unicycle, steered by a point ahead of its axle (the truth of the unicycle scenario).

A unicycle (axle at ``a``, heading ``θ``, forward speed ``v``, turn rate ``ω``) has no input
that moves its axle sideways, so a myopic controller that steers the axle sees one input do
nothing (relative degree > 2 sideways). The standard remedy is the point ``p = a + L h(θ)``,
``h = (cos θ, sin θ)``, a look-ahead ``L`` ahead of the axle: ``ṗ = v h + L ω h⊥``, full rank.
The plant's state is ``x = (p_1, p_2, θ)`` and its inputs are ``u = (v, s)`` with
``s = L ω`` the sideways speed of the point (so ``ω = s / L``):

.. math::

    \\dot p = R(θ)\\, u, \\qquad \\dot θ = s / L,

control-affine with ``f = 0`` and ``G(θ) = [R(θ); (0, 1/L)]``. Scaling ``ω`` by ``L`` makes
the position rows' gain a rotation, so ``‖(G_p(θ) - G_p(θ')) u‖ <= |θ - θ'| ‖u‖``: the side
information's constant is exactly 1 (:data:`~robust_myopic.studies.scenarios.unicycle.
UNICYCLE`).

Under a constant input the motion is exact in closed form (an arc): ``θ(t) = θ_0 + ω t`` and
``p(t) = p_0 + ∫_0^t R(θ(τ)) dτ u``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..._validate import FloatArray, as_vector, positive_float, positive_int

__all__ = ["Unicycle"]

def _rotation_integral(theta0: float, omega: float, t: FloatArray) -> tuple[FloatArray,
                                                                             FloatArray]:
    """``∫_0^t cos(θ_0 + ω τ) dτ`` and ``∫_0^t sin(θ_0 + ω τ) dτ`` (a series when ``ω t`` is
    tiny, so the straight line is exact too)."""
    phase = omega * t
    if abs(omega) * float(np.max(np.abs(t), initial=0.0)) > 1e-4:
        c = (np.sin(theta0 + phase) - np.sin(theta0)) / omega
        s = (np.cos(theta0) - np.cos(theta0 + phase)) / omega
        return c, s
    # Taylor series in ω t to third order (error below 1e-17 t for |ω t| <= 1e-4)
    c0, s0 = np.cos(theta0), np.sin(theta0)
    c = t * (c0 - s0 * phase / 2.0 - c0 * phase**2 / 6.0)
    s = t * (s0 + c0 * phase / 2.0 - s0 * phase**2 / 6.0)
    return c, s


class Unicycle:
    """The unicycle's look-ahead point and heading, ``x = (p_1, p_2, θ)``, ``u = (v, L ω)``.

    Parameters
    ----------
    lookahead : float
        Distance ``L`` (m, > 0) of the steered point ahead of the axle.

    Examples
    --------
    >>> import numpy as np
    >>> robot = Unicycle(4.0)
    >>> robot.propagate(np.zeros(3), np.array([1.0, 0.0]), 2.0, 2)[-1].round(6).tolist()
    [2.0, 0.0, 0.0]
    """

    def __init__(self, lookahead: float) -> None:
        self.lookahead = positive_float(lookahead, "lookahead")

    @property
    def n_states(self) -> int:
        """3: the point's position and the heading."""
        return 3

    @property
    def n_inputs(self) -> int:
        """2: forward speed ``v`` (m/s) and the point's sideways speed ``L ω`` (m/s)."""
        return 2

    def axle(self, states: ArrayLike) -> FloatArray:
        """Axle positions ``p - L h(θ)`` of states ``(..., 3)``."""
        x = np.asarray(states, dtype=float)
        return x[..., :2] - self.lookahead * np.stack([np.cos(x[..., 2]), np.sin(x[..., 2])],
                                                      axis=-1)

    def derivative(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """``(R(θ) u, u_2 / L)``."""
        xv, uv = as_vector(x, "x", 3), as_vector(u, "u", 2)
        c, s = np.cos(xv[2]), np.sin(xv[2])
        return np.array([c * uv[0] - s * uv[1], s * uv[0] + c * uv[1], uv[1] / self.lookahead])

    def propagate(self, x0: FloatArray, u: FloatArray, duration: float, steps: int) -> FloatArray:
        """Exact states at ``steps + 1`` equally spaced times of ``[0, duration]``, constant
        ``u`` (an arc of turn rate ``u_2 / L``)."""
        xv, uv = as_vector(x0, "x0", 3), as_vector(u, "u", 2)
        t = np.linspace(0.0, positive_float(duration, "duration"), positive_int(steps, "steps")
                        + 1)
        omega = float(uv[1]) / self.lookahead
        c, s = _rotation_integral(float(xv[2]), omega, t)
        out = np.empty((t.size, 3))
        out[:, 0] = xv[0] + c * uv[0] - s * uv[1]
        out[:, 1] = xv[1] + s * uv[0] + c * uv[1]
        out[:, 2] = xv[2] + omega * t
        return out
