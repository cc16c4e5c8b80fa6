"""Output maps: steer a function ``y = h(x)`` of the observed state, certified.

The predictors steer components of what the controller learns. By default that is the observed
state itself; with ``MyopicController(output_map=OutputMap(h, jacobian, ...))`` it is the output
``y = h(x)`` (a point ahead of a unicycle's axle, a body point of a rotating vehicle, a sensor's
reading): each cycle the controller maps the observed samples ``ŷ_k = h(x̂_k)``, learns ``ẏ``
from them and decides on the outputs — the goodness, the obstacles, the state constraints and
the predictor's indices all refer to ``y``.

The set of true outputs is derived, not assumed. With the true state ``x_k = x̂_k + d_k``,
``d`` in the controller's uncertainty set, Taylor's theorem with a bound ``C_i`` on the second
derivatives of ``h_i`` gives

.. math::

    h(x̂_k + d_k) - h(x̂_k) = J(x̂_k)\\, d_k + r_k, \\qquad
    |r_{k,i}| \\le \\tfrac12\\, |d_k|^\\top C_i\\, |d_k| \\le \\tfrac12\\, b^\\top C_i\\, b,

with ``J`` the user's Jacobian and ``b`` the set's per-component bound. :class:`ImageSet` is
that set in generator form: the state set's generators mapped by ``J(x̂_k)`` per sample, plus
one interval per output component and sample for the remainder — so every formulation uses it
unchanged, and the certificate covers the output error exactly as stated (it rests on the
curvature bound; ``curvature=0`` is exact only for an affine ``h``). Derivation:
``formulations/output-maps.md``.

An output map is for the observation side only: the consistent-set memory and the window model
identification work on observed states, and side information bounds the learned dynamics'
change *in the learned coordinates*, which an output's dynamics ``ẏ = J(x) (f + G u)`` do not
have in general — the controller rejects those combinations with an error that says so.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import block_diag

from ._validate import FloatArray, as_array, check_callable, positive_int
from .errors import DimensionError, InvalidParameterError, NonFiniteError
from .uncertainty import Generator, UncertaintySet, support

__all__ = ["ImageSet", "OutputMap"]


class OutputMap:
    """The output ``y = h(x)`` a controller steers, with its Jacobian and curvature bound.

    Parameters
    ----------
    function : callable
        ``h(x) -> (p,)`` for one state ``x`` of shape ``(n,)``.
    jacobian : callable
        ``J(x) -> (p, n)``, the derivative of ``h`` at ``x`` (check it with
        :meth:`check_jacobian`).
    n_states, n_outputs : int
        ``n`` and ``p``.
    curvature : float or array_like, shape (p, n, n), optional
        A bound on the second derivatives of ``h`` over the states the run visits (plus the
        uncertainty): a scalar ``c`` bounds the operator norm of every component's Hessian,
        ``|r_i| <= c ‖d‖² / 2``; an array bounds each Hessian entry,
        ``|∂²h_i / ∂x_a ∂x_b| <= C[i, a, b]`` (tightest where ``h`` bends in few states).
        Default 0: exact for an affine ``h`` only.
    name : str, optional
        Recorded with the controller's parameters.

    Raises
    ------
    InvalidParameterError, DimensionError, NonFiniteError
        A function that is not callable, a dimension below 1, a negative or non-finite or
        wrongly shaped curvature.

    Examples
    --------
    A point ``L`` ahead of a unicycle's axle (state ``x, y, θ``): ``h`` bends only in ``θ``,
    ``|∂²h_i / ∂θ²| <= L``.

    >>> import numpy as np
    >>> L = 0.5
    >>> C = np.zeros((2, 3, 3)); C[:, 2, 2] = L
    >>> ahead = OutputMap(lambda x: x[:2] + L * np.array([np.cos(x[2]), np.sin(x[2])]),
    ...                   lambda x: np.array([[1.0, 0.0, -L * np.sin(x[2])],
    ...                                       [0.0, 1.0, L * np.cos(x[2])]]),
    ...                   n_states=3, n_outputs=2, curvature=C)
    >>> ahead.outputs(np.array([[0.0, 0.0, 0.0]])).round(3).tolist()
    [[0.5, 0.0]]
    """

    def __init__(self, function: Callable[[FloatArray], ArrayLike],
                 jacobian: Callable[[FloatArray], ArrayLike], *, n_states: int, n_outputs: int,
                 curvature: float | ArrayLike = 0.0, name: str = "output") -> None:
        self._h = check_callable(function, "function", "h(x) -> (n_outputs,)")
        self._J = check_callable(jacobian, "jacobian", "J(x) -> (n_outputs, n_states)")
        self.n_states = positive_int(n_states, "n_states")
        self.n_outputs = positive_int(n_outputs, "n_outputs")
        self.curvature = self._curvature(curvature)
        self.name = str(name)

    def _curvature(self, value: float | ArrayLike) -> FloatArray:
        """The entrywise Hessian bound, shape ``(p, n, n)`` (a scalar kept as ``(p, 1, 1)``)."""
        arr = as_array(value, "curvature", finite=False)
        if not np.all(np.isfinite(arr)):
            raise NonFiniteError(f"curvature must be finite, got {arr.tolist()}; a map without "
                                 "a finite curvature bound has no certified output set")
        if np.any(arr < 0):
            raise InvalidParameterError(f"curvature must be >= 0 (a bound), got {arr.tolist()}")
        p, n = self.n_outputs, self.n_states
        if arr.ndim == 0:
            return np.full((p, 1, 1), float(arr))
        if arr.shape != (p, n, n):
            raise DimensionError(f"curvature must be a scalar or of shape ({p}, {n}, {n}) "
                                 f"(output, state, state), got {arr.shape}")
        return np.array(arr, dtype=float)

    @classmethod
    def components(cls, indices: Sequence[int], n_states: int) -> OutputMap:
        """The linear map selecting state ``indices`` (curvature 0: the set is exact)."""
        idx = [int(i) for i in indices]
        n = positive_int(n_states, "n_states")
        if not idx or any(not 0 <= i < n for i in idx):
            raise DimensionError(f"indices must be state indices in 0 … {n - 1}, got {idx}")
        S = np.eye(n)[idx]
        return cls(lambda x: S @ x, lambda x: S, n_states=n, n_outputs=len(idx),
                   name=f"components {idx}")

    def _check(self, value: ArrayLike, shape: tuple[int, ...], what: str) -> FloatArray:
        arr = np.asarray(value, dtype=float)
        if arr.shape != shape:
            raise DimensionError(f"the output map's {what} returned shape {arr.shape}, "
                                 f"expected {shape}; return {what} of every output")
        if not np.all(np.isfinite(arr)):
            raise NonFiniteError(f"the output map's {what} returned NaN/inf at a state the "
                                 "run visits; give a map defined on every state")
        return arr

    def states(self, states: ArrayLike) -> FloatArray:
        """``states`` checked: finite, shape ``(S, n)``."""
        X = as_array(states, "states")
        if X.ndim != 2 or X.shape[1] != self.n_states:
            raise DimensionError(f"states must have shape (samples, {self.n_states}), got "
                                 f"{X.shape}")
        return X

    def outputs(self, states: ArrayLike) -> FloatArray:
        """``h`` of every row of ``states`` (``(S, n)``), shape ``(S, p)``."""
        X = self.states(states)
        return np.array([self._check(self._h(x.copy()), (self.n_outputs,), "function")
                         for x in X]).reshape(X.shape[0], self.n_outputs)

    def jacobians(self, states: ArrayLike) -> FloatArray:
        """``J`` at every row of ``states``, shape ``(S, p, n)``."""
        X = self.states(states)
        shape = (self.n_outputs, self.n_states)
        return np.array([self._check(self._J(x.copy()), shape, "jacobian") for x in X]
                        ).reshape(X.shape[0], *shape)

    def remainder(self, bounds: FloatArray) -> FloatArray:
        """``max |r_i|`` over perturbations ``|d| <= bounds`` (per component), shape ``(p,)``."""
        b = np.asarray(bounds, dtype=float)
        C = self.curvature
        if C.shape[1:] == (1, 1):
            return 0.5 * C[:, 0, 0] * float(b @ b)
        return 0.5 * np.einsum("a,iab,b->i", b, C, b)

    def image(self, uncertainty: UncertaintySet, observations: ArrayLike) -> ImageSet:
        """The set of output perturbations ``h(x̂_k + d_k) - h(x̂_k)``, ``d`` in ``uncertainty``
        (:class:`ImageSet`), for one cycle's observed states ``(S, n)``."""
        X = self.states(observations)
        bounds = uncertainty.sample_bounds(self.n_states)
        return ImageSet(uncertainty, self.jacobians(X), self.remainder(bounds))

    def check_jacobian(self, x: ArrayLike, tol: float = 1e-5, step: float = 1e-6) -> float:
        """Compare :attr:`jacobian` with central differences of ``h`` at ``x``; returns the
        largest difference.

        Raises
        ------
        InvalidParameterError
            When it exceeds ``tol (1 + max |J|)``: the Jacobian is not the derivative of ``h``.
        """
        x0 = self.states(np.reshape(as_array(x, "x"), (1, -1)))[0]
        J = self.jacobians(x0[None])[0]
        cols = [(self.outputs((x0 + step * e)[None])[0] - self.outputs((x0 - step * e)[None])[0])
                / (2 * step) for e in np.eye(self.n_states)]
        diff = float(np.max(np.abs(np.stack(cols, axis=1) - J)))
        if diff > tol * (1.0 + float(np.max(np.abs(J)))):
            raise InvalidParameterError(
                f"the output map's jacobian differs from central differences of its function by "
                f"{diff:.3g} at x = {x0.tolist()}; give J(x) = ∂h/∂x (rows: outputs)")
        return diff

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description (the functions by name only)."""
        C = self.curvature
        return {"name": self.name, "n_states": self.n_states, "n_outputs": self.n_outputs,
                "curvature": float(C[0, 0, 0]) if C.shape[1:] == (1, 1) else C.tolist()}


class ImageSet(UncertaintySet):
    """The output perturbations of one cycle: ``e_k = J_k d_k + r_k``, ``d`` in a state set,
    ``|r_k,i| <= remainder[i]`` (see the module docstring).

    Parameters
    ----------
    base : UncertaintySet
        The set of state perturbations.
    jacobians : array_like, shape (S, p, n)
        ``J`` at each observed sample.
    remainder : array_like, shape (p,)
        The Taylor remainder's bound per output component.
    """

    def __init__(self, base: UncertaintySet, jacobians: ArrayLike, remainder: ArrayLike) -> None:
        self.base = base
        self.jacobians = as_array(jacobians, "jacobians")
        self.remainder = as_array(remainder, "remainder")
        if self.jacobians.ndim != 3 or self.remainder.shape != self.jacobians.shape[1:2]:
            raise DimensionError(f"jacobians must be (S, p, n) and remainder (p,), got "
                                 f"{self.jacobians.shape} and {self.remainder.shape}")
        self._generator: Generator | None = None  # built once: the set is fixed

    def _dims(self, n_outputs: int, n_samples: int) -> None:
        S, p, _ = self.jacobians.shape
        if (n_outputs, n_samples) != (p, S):
            raise DimensionError(f"this cycle's output set holds {S} samples of {p} outputs; "
                                 f"the problem asks for {n_samples} of {n_outputs}")

    def generator(self, n_states: int, n_samples: int) -> Generator:
        """The base generators mapped by ``blockdiag(J_k)``, then one interval per non-zero
        remainder component and sample (``n_states`` is the output dimension here)."""
        self._dims(n_states, n_samples)
        if self._generator is None:
            S, p, n = self.jacobians.shape
            base = self.base.generator(n, S)
            T = block_diag(*self.jacobians) @ base.T
            radii = np.tile(self.remainder, S)
            idx = np.flatnonzero(radii > 0)
            R = np.zeros((S * p, idx.size))
            R[idx, np.arange(idx.size)] = radii[idx]
            self._generator = Generator(np.hstack([T, R]), tuple(base.blocks) + (1,) * idx.size)
        return self._generator

    def sample_bounds(self, n_states: int) -> FloatArray:
        """The support of every output row, largest over the samples."""
        S = self.jacobians.shape[0]
        gen = self.generator(n_states, S)
        rows = support(gen.T, gen.block_slices())
        return np.asarray(rows.reshape(S, n_states).max(axis=0), dtype=float)

    def _contains(self, d: FloatArray, tol: float) -> bool:
        """Exact membership: ``min max_b ‖z_b‖`` subject to ``‖T z - d‖_∞ <= tol`` is at most 1
        (a small conic program)."""
        import cvxpy as cp

        S, p = d.shape
        gen = self.generator(p, S)
        if gen.n_uncertain == 0:
            return bool(np.all(np.abs(d) <= tol))
        z, t = cp.Variable(gen.n_uncertain), cp.Variable()
        cons = [cp.norm(gen.T @ z - d.reshape(-1), "inf") <= tol]
        cons += [cp.norm(z[s], 2) <= t for s in gen.block_slices()]
        prob = cp.Problem(cp.Minimize(t), cons)
        prob.solve(solver="CLARABEL")
        return bool(prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and t.value is not None
                    and float(t.value) <= 1.0 + 1e-7)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {"type": "output-image", "base": self.base.to_dict(),
                "remainder": self.remainder.tolist(), "samples": int(self.jacobians.shape[0])}
