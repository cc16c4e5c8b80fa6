"""Solver registry: formulations are chosen by name, and grouped by tags.

Every solver takes a :class:`~robust_myopic.problem.Problem` and returns a
:class:`~robust_myopic.decision.Decision`. Tags say what a formulation is:
``"exact"`` (the reference: its worst case and safety test are exact) or
``"conic"`` (a convex program compiled once and re-solved each cycle; its value
is a certified lower bound); ``"socp"``/``"sdp"`` the cone it needs.

>>> from robust_myopic.solvers import available_formulations
>>> "sampling" in available_formulations()
True
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from ..decision import Decision
from ..errors import UnknownFormulationError
from ..problem import Problem
from .sampling import SamplingSolver

__all__ = [
    "Solver",
    "available_formulations",
    "check_formulation",
    "formulations_tagged",
    "make_solver",
    "register_formulation",
]


class Solver(Protocol):
    """What a formulation provides."""

    name: str

    def solve(self, problem: Problem) -> Decision:
        """Decide for one problem."""
        ...


SolverFactory = Callable[[dict[str, Any] | None, str | None], Solver]

_REGISTRY: dict[str, SolverFactory] = {}
_TAGS: dict[str, frozenset[str]] = {}


def register_formulation(name: str, factory: SolverFactory, tags: tuple[str, ...] = ()) -> None:
    """Register a formulation under ``name`` (``factory(options, solver) -> Solver``).

    ``tags`` group it (e.g. ``("conic", "socp")``; see the module docstring).
    """
    _REGISTRY[name] = factory
    _TAGS[name] = frozenset(tags)


def formulations_tagged(tag: str) -> tuple[str, ...]:
    """Registered formulations carrying ``tag``, in registration order."""
    return tuple(name for name in _REGISTRY if tag in _TAGS.get(name, frozenset()))


def available_formulations() -> list[str]:
    """Names accepted by :func:`make_solver`, sorted."""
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


def make_solver(
    formulation: str, options: dict[str, Any] | None = None, solver: str | None = None
) -> Solver:
    """Instantiate a formulation by name.

    Parameters
    ----------
    formulation : str
        One of :func:`available_formulations`.
    options : dict, optional
        Formulation options (unknown keys raise
        :class:`~robust_myopic.errors.UnknownOptionError`).
    solver : str, optional
        Numerical solver of a conic formulation (e.g. ``"CLARABEL"``); the
        sampling solver accepts only None.

    Raises
    ------
    UnknownFormulationError
        If ``formulation`` is not registered (the message lists valid names).
    """
    return _REGISTRY[check_formulation(formulation)](options, solver)


def _sampling(options: dict[str, Any] | None, solver: str | None) -> Solver:
    if solver is not None:
        raise UnknownFormulationError(
            f"the sampling formulation uses no numerical solver; got solver={solver!r} "
            "(pass solver=None, or choose a conic formulation)"
        )
    return SamplingSolver(options)


register_formulation("sampling", _sampling, tags=("exact",))


def _register_conic() -> None:
    from .conic import BoxSOCP, ConicFormulation, CuttingSet, EllipsoidSDP, EllipsoidSOCP

    def factory(cls: type[ConicFormulation]) -> SolverFactory:
        def make(options: dict[str, Any] | None, solver: str | None) -> Solver:
            return cls(options, solver)

        return make

    for cls, cone in ((BoxSOCP, "socp"), (EllipsoidSOCP, "socp"), (EllipsoidSDP, "sdp"),
                      (CuttingSet, "socp")):
        register_formulation(cls.name, factory(cls), tags=("conic", cone))


_register_conic()
