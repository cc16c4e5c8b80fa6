"""Formulations chosen by name (:mod:`.registry`): the exact reference and the conic ones.

Every formulation takes a :class:`~robust_myopic.problem.Problem` and returns a
:class:`~robust_myopic.decision.Decision`. Importing this package registers the
formulations of :mod:`.exact.sampling` (the exact reference, tag ``"exact"``) and of
:mod:`.conic` (tag ``"conic"``, with ``"socp"`` or ``"sdp"``); each registers itself
with one line at the end of its module.

>>> from robust_myopic.solvers import available_formulations
>>> "sampling" in available_formulations()
True
"""

from __future__ import annotations

from . import conic as _conic  # noqa: F401  (registers the conic formulations)

# registration order: the exact reference, then the conic formulations
from .exact import sampling as _sampling  # noqa: F401  (registers the exact reference)
from .registry import (
    Formulation,
    FormulationFactory,
    Solver,
    available_formulations,
    check_formulation,
    formulations_tagged,
    make_formulation,
    make_solver,
    register_formulation,
)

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
