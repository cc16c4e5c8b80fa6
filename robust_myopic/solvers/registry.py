"""The formulation registry: every formulation is made by name and grouped by tags.

A formulation is what is solved (``"sampling"``, ``"box-socp"``, ...); the numerical
solver (``solver="CLARABEL"``, ...) is a separate argument of :func:`make_formulation`.
Each formulation module registers itself with one line at its end::

    register_formulation(BoxSOCP.name, BoxSOCP, tags=("conic", "socp"))

where the factory is called as ``factory(options, solver)`` (a class whose constructor
takes ``(options, solver)`` serves). Tags say what a formulation is: ``"exact"`` (the
reference: its worst case and safety test are exact) or ``"conic"`` (a convex program
compiled once and re-solved each cycle; its value is a certified lower bound);
``"socp"``/``"sdp"`` the cone it needs. Adding a formulation is one module with its
class and that line, imported by its package (``solvers/conic/__init__.py`` or
``solvers/exact/sampling.py``'s importer, :mod:`robust_myopic.solvers`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any, Protocol

from ..decision import Decision
from ..errors import UnknownFormulationError
from ..problem import Problem

__all__ = [
    "Formulation",
    "FormulationFactory",
    "Solver",
    "available_formulations",
    "check_formulation",
    "formulations_tagged",
    "make_formulation",
    "make_solver",
    "register_formulation",
]


class Formulation(Protocol):
    """What a formulation provides: its registry name and one decision per problem."""

    name: str

    def solve(self, problem: Problem) -> Decision:
        """Decide for one problem."""
        ...


#: Deprecated name of :class:`Formulation` (it is a formulation, not a numerical solver).
Solver = Formulation

#: ``factory(options, solver) -> Formulation``.
FormulationFactory = Callable[[dict[str, Any] | None, str | None], Formulation]

_REGISTRY: dict[str, FormulationFactory] = {}
_TAGS: dict[str, frozenset[str]] = {}


def register_formulation(name: str, factory: FormulationFactory,
                         tags: tuple[str, ...] = ()) -> None:
    """Register a formulation under ``name`` (``factory(options, solver) -> Formulation``).

    ``tags`` group it (e.g. ``("conic", "socp")``; see the module docstring).
    """
    _REGISTRY[name] = factory
    _TAGS[name] = frozenset(tags)


def formulations_tagged(tag: str) -> tuple[str, ...]:
    """Registered formulations carrying ``tag``, in registration order."""
    return tuple(name for name in _REGISTRY if tag in _TAGS.get(name, frozenset()))


def available_formulations() -> list[str]:
    """Names accepted by :func:`make_formulation`, sorted."""
    return sorted(_REGISTRY)


def check_formulation(formulation: object, name: str = "formulation") -> str:
    """Return ``formulation`` if it is registered.

    Raises
    ------
    UnknownFormulationError
        If it is not (the message names ``name`` and lists the valid names).
    """
    if not isinstance(formulation, str) or formulation not in _REGISTRY:
        raise UnknownFormulationError(
            f"unknown {name} {formulation!r}; valid formulations are "
            f"{available_formulations()}"
        )
    return formulation


def make_formulation(
    formulation: str, options: dict[str, Any] | None = None, solver: str | None = None
) -> Formulation:
    """Instantiate a formulation by name.

    Parameters
    ----------
    formulation : str
        One of :func:`available_formulations`.
    options : dict, optional
        Formulation options (unknown keys raise
        :class:`~robust_myopic.errors.UnknownOptionError`).
    solver : str, optional
        Numerical solver (e.g. ``"CLARABEL"``, the default of every formulation; the
        sampling formulation's exact safety test accepts only Clarabel).

    Raises
    ------
    UnknownFormulationError
        If ``formulation`` is not registered (the message lists valid names).
    UnknownSolverError
        If the formulation cannot use ``solver`` (the message lists what it can use).
    """
    return _REGISTRY[check_formulation(formulation)](options, solver)


def make_solver(
    formulation: str, options: dict[str, Any] | None = None, solver: str | None = None
) -> Formulation:
    """Deprecated name of :func:`make_formulation` (it makes a formulation; removed in 0.2)."""
    warnings.warn("make_solver is deprecated: it makes a formulation; use make_formulation",
                  DeprecationWarning, stacklevel=2)
    return make_formulation(formulation, options, solver)
