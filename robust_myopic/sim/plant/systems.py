"""True dynamics (the plant). Only simulation and scenarios import this module.

A plant is a control-affine system ``x' = f(x) + g(x) u``. The controller never
sees ``f`` or ``g``: it only receives observations produced by
:mod:`robust_myopic.sim.simulate`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from ..._validate import (
    FloatArray,
    as_matrix,
    as_vector,
    check_callable,
    positive_float,
    positive_int,
)
from ...errors import DimensionError, NonFiniteError

__all__ = [
    "ControlAffineSystem",
    "DoubleIntegrator",
    "LinearSystem",
    "NonlinearSystem",
    "Plant",
]


class Plant(Protocol):
    """What the simulator needs from a true system."""

    @property
    def n_states(self) -> int:
        """Dimension n of the state."""
        ...

    @property
    def n_inputs(self) -> int:
        """Dimension m of the input."""
        ...

    def propagate(self, x0: FloatArray, u: FloatArray, duration: float, steps: int) -> FloatArray:
        """States at ``steps + 1`` equally spaced times of ``[0, duration]``, constant ``u``."""
        ...


class NonlinearSystem:
    """A general plant ``x' = F(x, u)`` integrated with scipy (truth simulation only).

    The controller assumes a control-affine plant; a plant that is not (an input saturation, a
    drag quadratic in the input) is simulated by this class, and the side information must
    then bound its departure from the learned model too.

    Parameters
    ----------
    dynamics : callable
        ``F(x, u) -> (n,)``, called with 1-D float arrays.
    n_states, n_inputs : int
        Dimensions n and m.
    rtol, atol : float, optional
        Tolerances of :func:`scipy.integrate.solve_ivp` (method DOP853).

    Raises
    ------
    InvalidParameterError
        ``dynamics`` is not callable, or a dimension or tolerance is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> pendulum = NonlinearSystem(lambda x, u: np.array([x[1], -np.sin(x[0]) + u[0]]), 2, 1)
    >>> pendulum.derivative([0.0, 1.0], [0.5]).tolist()
    [1.0, 0.5]
    """

    def __init__(
        self,
        dynamics: Callable[[FloatArray, FloatArray], FloatArray],
        n_states: int,
        n_inputs: int,
        *,
        rtol: float = 1e-10,
        atol: float = 1e-12,
    ) -> None:
        self._F = check_callable(dynamics, "dynamics", "F(x, u) -> (n,)")
        self._n = positive_int(n_states, "n_states")
        self._m = positive_int(n_inputs, "n_inputs")
        self.rtol = positive_float(rtol, "rtol")
        self.atol = positive_float(atol, "atol")

    @property
    def n_states(self) -> int:
        """Dimension n of the state."""
        return self._n

    @property
    def n_inputs(self) -> int:
        """Dimension m of the input."""
        return self._m

    def _rhs(self, x: FloatArray, u: FloatArray) -> FloatArray:
        return np.asarray(self._F(x, u), dtype=float)

    def derivative(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """The true derivative at ``x`` under ``u``, checked.

        Raises
        ------
        DimensionError
            The user's function returned the wrong shape (the message names it).
        NonFiniteError
            It returned NaN or inf (the message gives ``x`` and ``u``).
        """
        xv = as_vector(x, "x", self._n)
        uv = as_vector(u, "u", self._m)
        out = self._rhs(xv, uv)
        if out.shape != (self._n,):
            raise DimensionError(f"the plant's derivative must have shape ({self._n},), got "
                                 f"{out.shape}; check its dynamics for n_states={self._n}")
        if not np.all(np.isfinite(out)):
            raise NonFiniteError(f"the plant's derivative is not finite at x={xv.tolist()}, "
                                 f"u={uv.tolist()}: {out.tolist()}")
        return out

    def propagate(self, x0: FloatArray, u: FloatArray, duration: float, steps: int) -> FloatArray:
        """Integrate under constant ``u``; states at ``steps + 1`` equally spaced times.

        Raises
        ------
        DimensionError, NonFiniteError
            As :meth:`derivative` at ``x0``; or the integration produced NaN/inf or failed.
        """
        x0v = as_vector(x0, "x0", self._n)
        uv = as_vector(u, "u", self._m)
        duration = positive_float(duration, "duration")
        steps = positive_int(steps, "steps")
        times = np.linspace(0.0, duration, steps + 1)
        self.derivative(x0v, uv)  # shapes and finiteness, said in the user's terms

        def rhs(_t: float, x: FloatArray) -> FloatArray:
            return self._rhs(x, uv)

        sol = solve_ivp(
            rhs, (0.0, duration), x0v, method="DOP853", t_eval=times, rtol=self.rtol, atol=self.atol
        )
        if not sol.success or sol.y.shape[1] != steps + 1 or not np.all(np.isfinite(sol.y)):
            raise NonFiniteError(
                f"integration of the plant failed ({sol.message}); check x0 and u for the system"
            )
        return np.asarray(sol.y.T, dtype=np.float64)


class ControlAffineSystem(NonlinearSystem):
    """A control-affine system ``x' = f(x) + g(x) u`` integrated with scipy.

    The plant the method assumes; give it to :func:`~robust_myopic.sim.simulate.
    run_closed_loop` with a controller and an observation model.

    Parameters
    ----------
    drift : callable
        ``f(x) -> (n,)``.
    input_matrix : callable
        ``g(x) -> (n, m)``; column ``i`` is the paper's ``g_i``.
    n_states, n_inputs : int
        Dimensions n and m.
    rtol, atol : float, optional
        Tolerances of :func:`scipy.integrate.solve_ivp` (method DOP853).

    Raises
    ------
    InvalidParameterError
        ``drift`` or ``input_matrix`` is not callable; a dimension or tolerance not positive.

    Examples
    --------
    >>> import numpy as np
    >>> cart = ControlAffineSystem(lambda x: np.array([x[1], -0.1 * x[1]]),
    ...                            lambda x: np.array([[0.0], [1.0]]), 2, 1)
    >>> cart.derivative([0.0, 1.0], [2.0]).tolist()
    [1.0, 1.9]
    """

    def __init__(
        self,
        drift: Callable[[FloatArray], FloatArray],
        input_matrix: Callable[[FloatArray], FloatArray],
        n_states: int,
        n_inputs: int,
        *,
        rtol: float = 1e-10,
        atol: float = 1e-12,
    ) -> None:
        self._f = check_callable(drift, "drift", "f(x) -> (n,)")
        self._g = check_callable(input_matrix, "input_matrix", "g(x) -> (n, m)")
        super().__init__(self._affine, n_states, n_inputs, rtol=rtol, atol=atol)

    def _affine(self, x: FloatArray, u: FloatArray) -> FloatArray:
        return np.asarray(self._f(x), dtype=float) + np.asarray(self._g(x), dtype=float) @ u

    def derivative(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """The true derivative ``f(x) + g(x) u``, checked (the message names the function).

        Raises
        ------
        DimensionError, NonFiniteError
        """
        xv = as_vector(x, "x", self._n)
        g = np.asarray(self._g(xv), dtype=float)
        if g.shape != (self._n, self._m):
            raise DimensionError(
                f"input_matrix(x) must return shape {(self._n, self._m)}, got {g.shape}"
            )
        f = np.asarray(self._f(xv), dtype=float)
        if f.shape != (self._n,):
            raise DimensionError(f"drift(x) must return shape ({self._n},), got {f.shape}")
        return super().derivative(xv, u)


class LinearSystem:
    """A linear system ``x' = A x + B u + w`` propagated exactly (matrix exponential).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    w : array_like, shape (n,), optional
        Constant drift term (default zero).
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, w: ArrayLike | None = None) -> None:
        self.A = as_matrix(A, "A")
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise DimensionError(f"A must be square, got shape {self.A.shape}")
        self.B = as_matrix(B, "B", (n, None))
        self.w = np.zeros(n) if w is None else as_vector(w, "w", n)
        self._cache: dict[float, FloatArray] = {}

    @property
    def n_states(self) -> int:
        """Dimension n of the state."""
        return int(self.A.shape[0])

    @property
    def n_inputs(self) -> int:
        """Dimension m of the input."""
        return int(self.B.shape[1])

    def derivative(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """The true derivative ``A x + B u + w``."""
        return self.A @ as_vector(x, "x", self.n_states) + self.B @ as_vector(
            u, "u", self.n_inputs
        ) + self.w

    def _transition(self, h: float) -> FloatArray:
        """Augmented transition ``expm([[A, B, w], [0, 0, 0]] h)`` (cached per step)."""
        key = round(h, 15)
        phi = self._cache.get(key)
        if phi is None:
            n, m = self.n_states, self.n_inputs
            M = np.zeros((n + m + 1, n + m + 1))
            M[:n, :n] = self.A
            M[:n, n : n + m] = self.B
            M[:n, -1] = self.w
            phi = expm(M * h)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = phi
        return phi

    def propagate(self, x0: FloatArray, u: FloatArray, duration: float, steps: int) -> FloatArray:
        """Exact states at ``steps + 1`` equally spaced times under constant ``u``."""
        n = self.n_states
        x0v = as_vector(x0, "x0", n)
        uv = as_vector(u, "u", self.n_inputs)
        duration = positive_float(duration, "duration")
        steps = positive_int(steps, "steps")
        phi = self._transition(duration / steps)
        out = np.empty((steps + 1, n))
        aug = np.concatenate([x0v, uv, [1.0]])
        out[0] = x0v
        for k in range(steps):
            aug = phi @ aug
            out[k + 1] = aug[:n]
        return out


class DoubleIntegrator(LinearSystem):
    """``dim`` decoupled double integrators: state ``[position, velocity]``, input acceleration.

    Example 1 of the paper is ``DoubleIntegrator(2)``: ``x1' = x3, x2' = x4, x3' = u1,
    x4' = u2``.
    """

    def __init__(self, dim: int = 2) -> None:
        d = positive_int(dim, "dim")
        A = np.zeros((2 * d, 2 * d))
        A[:d, d:] = np.eye(d)
        B = np.zeros((2 * d, d))
        B[d:, :] = np.eye(d)
        super().__init__(A, B)
        self.dim = d

    def propagate(self, x0: FloatArray, u: FloatArray, duration: float, steps: int) -> FloatArray:
        """Exact closed form ``r + t w + t^2 u / 2``, ``w + t u``."""
        d = self.dim
        x0v = as_vector(x0, "x0", 2 * d)
        uv = as_vector(u, "u", d)
        duration = positive_float(duration, "duration")
        steps = positive_int(steps, "steps")
        t = np.linspace(0.0, duration, steps + 1)[:, None]
        r = x0v[:d] + t * x0v[d:] + 0.5 * t**2 * uv
        w = x0v[d:] + t * uv
        out = np.hstack([r, w])
        if not np.all(np.isfinite(out)):
            raise NonFiniteError("double-integrator propagation produced non-finite states")
        return out
