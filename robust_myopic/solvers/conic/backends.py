"""The numerical solvers (backends) of the conic formulations and their default options.

A conic formulation is solved by one backend, chosen by ``solver=`` (see
:data:`~robust_myopic.solvers.conic.base.SOLVERS`). The backends do not stop at the same
point: an interior-point solver (Clarabel, MOSEK) stops ~1e-8 from the optimum, a
first-order one (SCS) at cvxpy's default ``eps_abs = eps_rel = 1e-5`` stops far enough
from it that the decisions differ (up to 1.3 % of the input bound on Fig. s2, a different
fallback count). The value a conic decision reports is recomputed in numpy from the
returned input (:mod:`.certify`), so a less accurate solve gives a worse — still
certified — decision, never an unsafe one: the defaults below are about the *same
decisions* on every backend, not about safety.

:data:`DEFAULT_OPTIONS` is the table of each backend's defaults, chosen so that the
backends give the same decisions (measured: Fig. s2's ten runs and the default-body robust
landing, closed loop, SCS within 6.6e-6 of the input bound of Clarabel's inputs, the same
outcomes; cvxpy's SCS default moved them by up to 1.3e-2):

========  ===================================================  ==============================
backend   defaults                                             why
========  ===================================================  ==============================
CLARABEL  none (Clarabel's own: ``tol_gap_abs = tol_gap_rel =  the reference: interior point,
          tol_feas = 1e-8``, ``max_iter = 200``)               ~1e-8 from the optimum
SCS       ``eps_abs = eps_rel = 1e-7`` (SCS's ``max_iters =    the loosest measured that
          100000``, ``eps_infeas = 1e-7``)                     agrees (1e-9 too, no faster;
                                                               cvxpy's 1e-5 does not)
MOSEK     ``mosek_params``: the interior-point relative gap    as Clarabel's ~1e-8; not
          and feasibility tolerances at 1e-9                   installed here: unmeasured
========  ===================================================  ==============================

Supported, with one limit measured: SCS on the ``cutting-set`` formulation of Example 1
stops at ``max_iters`` on most of its cut programs (at every eps from 1e-6 to 1e-8), so its
decisions there are 2e-3 to 1e-2 of the bound from Clarabel's and a decision takes seconds;
on random instances it agrees (≤ 5e-6). Use Clarabel (or MOSEK) for ``cutting-set``.

The user's ``solver_options`` override these key by key (:func:`backend_options`: a key
given replaces the default of that key, the other defaults stay; a dictionary value —
MOSEK's ``mosek_params`` — is merged key by key the same way).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cvxpy as cp

from ...errors import UnknownOptionError, UnknownSolverError

__all__ = ["BACKENDS", "DEFAULT_OPTIONS", "backend_options", "check_backend",
           "installed_backends"]

#: The backends a conic formulation accepts, with what each needs: every one solves the
#: SOC formulations and the SDP one (``ellipsoid-sdp``); ``"CODEGEN"`` is the generated
#: C solver of an export (``codegen_dir``; SOC formulations only, checked at load).
BACKENDS: dict[str, str] = {
    "CLARABEL": "interior point (default; a cvxpy dependency)",
    "SCS": "first order (a cvxpy dependency)",
    "MOSEK": "interior point (commercial: python -m pip install mosek, and a licence)",
    "CODEGEN": "the generated C solver of a robust-myopic export (option codegen_dir)",
}

_MOSEK_TOL = 1e-9

#: Each backend's default options (the module docstring's table); the user's
#: ``solver_options`` override them key by key (:func:`backend_options`).
DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {},
    "SCS": {"eps_abs": 1e-7, "eps_rel": 1e-7},
    "MOSEK": {"mosek_params": {"MSK_DPAR_INTPNT_CO_TOL_REL_GAP": _MOSEK_TOL,
                               "MSK_DPAR_INTPNT_CO_TOL_PFEAS": _MOSEK_TOL,
                               "MSK_DPAR_INTPNT_CO_TOL_DFEAS": _MOSEK_TOL}},
}


def installed_backends() -> list[str]:
    """The backends of :data:`BACKENDS` usable here (installed in cvxpy; ``"CODEGEN"``
    always: its export is checked when loaded)."""
    have = set(cp.installed_solvers())
    return [name for name in BACKENDS if name == "CODEGEN" or name in have]


def check_backend(solver: object, owner: str) -> str:
    """The backend name of ``solver`` (None: ``"CLARABEL"``; case-insensitive).

    Raises
    ------
    UnknownSolverError
        ``solver`` is not in :data:`BACKENDS` or not installed; the message names the
        ``solver`` parameter, lists the installed backends and says how to install MOSEK.
    """
    name = "CLARABEL" if solver is None else str(solver).upper()
    valid = installed_backends()
    if name in valid:
        return name
    why = (f"{name} is not installed here" if name in BACKENDS else
           f"{name} is not a supported backend; supported: {list(BACKENDS)}")
    raise UnknownSolverError(
        f"unknown or unavailable solver {solver!r} for {owner} ({why}); valid solvers are "
        f"{valid}: pass one as solver= (None: CLARABEL); MOSEK needs "
        f"'python -m pip install mosek' and a licence"
    )


def backend_options(solver: str, options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The options ``solver`` is called with: :data:`DEFAULT_OPTIONS` overridden key by key
    by ``options`` (a dictionary value merged one level down the same way).

    Raises
    ------
    UnknownOptionError
        With ``solver="CLARABEL"``, a key that is not a Clarabel setting (the message
        names ``solver_options`` and lists the settings). Other backends check their
        keys when called (an unknown key is then a ``"solver_error"`` status).
    """
    user = dict(options or {})
    if solver == "CLARABEL":
        _check_clarabel(user)
    merged = {key: dict(value) if isinstance(value, dict) else value
              for key, value in DEFAULT_OPTIONS.get(solver, {}).items()}
    for key, value in user.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def _check_clarabel(options: Mapping[str, Any]) -> None:
    """Raise :class:`UnknownOptionError` for a key that is not a Clarabel setting."""
    import clarabel

    settings = clarabel.DefaultSettings()
    valid = sorted(k for k in dir(settings) if not k.startswith("_") and k != "default")
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise UnknownOptionError(
            f"solver_options {unknown} are not Clarabel settings; pass solver_options "
            f"keys among {valid} (or choose another solver=)"
        )
