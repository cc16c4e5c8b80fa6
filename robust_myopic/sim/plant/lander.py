"""The lander in the asteroid's body-fixed rotating frame (paper eq. "moddyn").

State ``x = (r, v)`` in the body-fixed frame, input ``u`` (thrust acceleration)::

    r' = v
    v' = -2 ω × v - ω × (ω × r) + ∇U(r) + u + p,     ω = (0, 0, ω)

i.e. ``v_x' = 2ω v_y + ω² r_x + ∂U/∂r_x + u_x + p_x``, ``v_y' = -2ω v_x + ω² r_y +
∂U/∂r_y + u_y + p_y``, ``v_z' = ∂U/∂r_z + u_z + p_z``. With ``u = p = 0`` the
Jacobi integral ``½‖v‖² - ½ω²(r_x² + r_y²) - U`` is conserved.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from ..._validate import FloatArray, as_vector, positive_float, positive_int
from ...errors import NonFiniteError

__all__ = ["BENNU_OMEGA", "BENNU_SPIN_PERIOD_H", "AsteroidLander", "Gravity", "spin_rate"]

#: Bennu's sidereal spin period (hours).
BENNU_SPIN_PERIOD_H = 4.296057
#: Bennu's spin rate (rad/s) about +z.
BENNU_OMEGA = 2.0 * np.pi / (BENNU_SPIN_PERIOD_H * 3600.0)



class Gravity(Protocol):
    """A gravity field: ``evaluate(points) -> (U, ∇U, ∇²U)``."""

    GM: float

    def evaluate(self, points: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Potential, acceleration and Laplacian at ``(N, 3)`` points."""
        ...


def spin_rate(period_hours: float) -> float:
    """Spin rate ``2π / period`` (rad/s) from a period in hours (> 0)."""
    return 2.0 * np.pi / (positive_float(period_hours, "spin period (hours)") * 3600.0)


class AsteroidLander:
    """Truth dynamics of a lander near a rotating small body.

    Parameters
    ----------
    gravity : Gravity
        Gravity field in the body-fixed frame.
    omega : float
        Spin rate about +z (rad/s, > 0).
    perturbation : array_like, shape (3,), optional
        Constant perturbing acceleration ``p`` (default 0).
    rtol, atol : float, optional
        Tolerances of :func:`scipy.integrate.solve_ivp` (DOP853).
    first_step : float, optional
        The step DOP853 tries first (s; capped at the interval). By default the whole
        interval: its error control rejects and shrinks a step the tolerances do not
        allow, so this only spares the start-up steps of :func:`solve_ivp`'s own guess
        (16 instead of 47 gravity evaluations per 2 s probe, positions within 6e-14 m of
        an ``rtol = 1e-13`` solution; ``docs/guide/benchmarks.md``, the truth simulator).
    """

    def __init__(
        self, gravity: Gravity, omega: float, perturbation: ArrayLike | None = None,
        *, rtol: float = 1e-10, atol: float = 1e-9, first_step: float | None = None,
    ) -> None:
        self.gravity = gravity
        self.omega = positive_float(omega, "omega")
        self.perturbation = np.zeros(3) if perturbation is None else as_vector(
            perturbation, "perturbation", 3)
        self.rtol = positive_float(rtol, "rtol")
        self.atol = positive_float(atol, "atol")
        self.first_step = None if first_step is None else positive_float(first_step, "first_step")

    @property
    def n_states(self) -> int:
        """6: position and velocity."""
        return 6

    @property
    def n_inputs(self) -> int:
        """3: thrust acceleration."""
        return 3

    def derivative(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """``x'`` at state ``x`` under input ``u``."""
        xv = as_vector(x, "x", 6)
        return self._rhs(xv, as_vector(u, "u", 3))

    def _rhs(self, x: FloatArray, u: FloatArray) -> FloatArray:
        w = self.omega
        r, v = x[:3], x[3:]
        acc = self.gravity.evaluate(r[None])[1][0]
        coriolis = np.array([2 * w * v[1], -2 * w * v[0], 0.0])
        centrifugal = np.array([w * w * r[0], w * w * r[1], 0.0])
        return np.concatenate([v, coriolis + centrifugal + acc + u + self.perturbation])

    def jacobi(self, x: ArrayLike) -> FloatArray:
        """Jacobi integral ``½‖v‖² - ½ω²(x² + y²) - U`` for states ``(..., 6)``."""
        X = np.atleast_2d(np.asarray(x, dtype=float))
        U = self.gravity.evaluate(X[:, :3])[0]
        return (0.5 * np.sum(X[:, 3:] ** 2, axis=1)
                - 0.5 * self.omega**2 * np.sum(X[:, :2] ** 2, axis=1) - U)

    def propagate(self, x0: FloatArray, u: FloatArray, duration: float, steps: int) -> FloatArray:
        """Integrate under constant ``u``: states at ``steps + 1`` equally spaced times."""
        xv = as_vector(x0, "x0", 6)
        uv = as_vector(u, "u", 3)
        duration = positive_float(duration, "duration")
        steps = positive_int(steps, "steps")
        times = np.linspace(0.0, duration, steps + 1)
        first = duration if self.first_step is None else min(self.first_step, duration)
        sol = solve_ivp(lambda _t, x: self._rhs(x, uv), (0.0, duration), xv, method="DOP853",
                        t_eval=times, rtol=self.rtol, atol=self.atol, first_step=first)
        if not sol.success or sol.y.shape[1] != steps + 1 or not np.all(np.isfinite(sol.y)):
            raise NonFiniteError(
                f"lander integration failed ({sol.message}); check the state and the input"
            )
        return np.asarray(sol.y.T, dtype=np.float64)
