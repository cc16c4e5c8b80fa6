"""Robust multi-stage NMPC with do-mpc (CasADi / IPOPT), given the true model: the other side
of ``robust-myopic compare`` (:mod:`robust_myopic.studies.compare`; the optional ``[compare]``
extra).

The design (why each choice: :mod:`robust_myopic.studies.compare`):

* the model is the plant's own equations (:class:`NMPCScene`, built from the simulated
  plant's matrices or parameters), integrated by do-mpc's orthogonal collocation (Radau,
  degree 2, ``elements`` finite elements per step);
* one step is one robust-myopic cycle, ``t_step = (m + 1) ε``: the input is held for it;
* the observation error is the uncertain parameter ``p`` of a scenario tree: the true state is
  the observed one plus ``p`` on the components that carry an error (``offset_index``, all of
  them positions), ``p`` takes every combination of ``{0, -Δ, +Δ}`` per component (the centre
  and the vertices of the error box, the nominal first), robust horizon 1 (``p`` is fixed
  along each branch: it is the offset of the current estimate, and the true model moves the
  true state exactly as the observed-frame one — the position does not enter the dynamics);
* every scenario's true position keeps ``radius + margin`` from the obstacle's centre at every
  collocation point (a hard constraint) and pays ``‖r + p - goal‖²`` per step (plus
  ``state_weights`` on the squared state per step and ``terminal_weights`` at the horizon's
  end) and ``input_weight ‖Δu‖²``;
* warm start: do-mpc's (the previous solution), with every branch's guess set to the nominal
  branch's before each solve (a branch left in another homotopy around the obstacle had frozen
  the unicycle at ``u = 0`` with IPOPT reporting success: e = 1 m, constant error);
* a failed solve (IPOPT not successful, an exception, a non-finite input) holds the previous
  input (``fallback="previous"``, status ``solver_error``) and restores the last good guess.

do-mpc and CasADi are imported on first use (:func:`import_do_mpc`), never by the package.
"""

from __future__ import annotations

import itertools
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_vector, positive_float
from ..errors import InvalidParameterError, MissingExtraError

__all__ = ["INSTALL_COMPARE", "NMPCController", "NMPCScene", "NMPCStep", "build_mpc",
           "import_do_mpc", "nmpc_versions"]

#: The command that installs the ``[compare]`` extra (do-mpc >= 4.6, CasADi >= 3.6).
INSTALL_COMPARE = ("python -m pip install -e '.[compare]' (in a source checkout; or "
                   "python -m pip install 'do-mpc>=4.6' 'casadi>=3.6')")


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in str(text).split(".")[:2] if p.isdigit())


def import_do_mpc() -> tuple[ModuleType, ModuleType]:
    """``(do_mpc, casadi)``, imported on first use (do-mpc's import-time notices silenced).

    Raises
    ------
    MissingExtraError
        do-mpc or CasADi is not installed, or older than 4.6 / 3.6 (the message gives the
        command).
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import casadi
            import do_mpc
    except ImportError as exc:
        raise MissingExtraError(
            f"robust-myopic compare needs do-mpc and CasADi, the optional [compare] extra: "
            f"{INSTALL_COMPARE}") from exc
    found = (str(getattr(do_mpc, "__version__", "0")), str(getattr(casadi, "__version__", "0")))
    if _version(found[0]) < (4, 6) or _version(found[1]) < (3, 6):
        raise MissingExtraError(
            f"robust-myopic compare needs do-mpc >= 4.6 and casadi >= 3.6, found "
            f"{found[0]} / {found[1]}: python -m pip install -U 'do-mpc>=4.6' 'casadi>=3.6'")
    return do_mpc, casadi


def nmpc_versions() -> dict[str, str]:
    """Versions of do-mpc, CasADi and the IPOPT CasADi ships (from its library's file name;
    ``"unknown"`` when it is not found)."""
    do_mpc, casadi = import_do_mpc()
    libs = sorted(Path(str(casadi.__file__)).parent.glob("libipopt*.[0-9]*.[0-9]*"))
    found = [p.name.split(".so.")[-1] if ".so." in p.name else p.name for p in libs]
    ipopt = next((v for v in found if v.count(".") == 2), "unknown")
    return {"do_mpc": str(getattr(do_mpc, "__version__", "unknown")),
            "casadi": str(getattr(casadi, "__version__", "unknown")), "ipopt": ipopt}


@dataclass(frozen=True)
class NMPCScene:
    """What the NMPC is given about a scene: its true dynamics and everything the scene states.

    Attributes
    ----------
    name : str
    n_states, n_inputs : int
    dynamics : callable
        ``(casadi, x, u) -> ẋ``: the plant's equations as a CasADi expression.
    position_index : tuple of int
        State indices of the position (cost and obstacle).
    offset_index : tuple of int
        State indices carrying observation error: the scenario tree's offsets (positions).
    goal : tuple of float
    obstacle_center : tuple of float
    obstacle_radius, margin : float
        The disk the NMPC keeps every scenario's position outside of, and the margin.
    lower, upper : tuple of float
        The input box U.
    t_step : float
        Seconds per step (one robust-myopic cycle; the input is held for it).
    horizon : int
        Steps of the prediction horizon.
    elements : int
        Collocation finite elements per step (the obstacle is checked at each collocation
        point).
    terminal_weights : tuple of float
        Weights of the squared states at the horizon's end (e.g. velocities: arrive at rest).
    state_weights : tuple of float, optional
        Weights of the squared states at every step (default none; e.g. velocities: damp the
        approach).
    input_weight : float
        Weight of the squared input change between steps.
    """

    name: str
    n_states: int
    n_inputs: int
    dynamics: Callable[[Any, Any, Any], Any]
    position_index: tuple[int, ...]
    offset_index: tuple[int, ...]
    goal: tuple[float, ...]
    obstacle_center: tuple[float, ...]
    obstacle_radius: float
    margin: float
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    t_step: float
    horizon: int
    elements: int
    terminal_weights: tuple[float, ...]
    input_weight: float = 0.1
    state_weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not set(self.offset_index) <= set(self.position_index):
            raise InvalidParameterError(
                "offset_index must be position components (the dynamics must not depend on the "
                f"offset state); got {self.offset_index} outside {self.position_index}")
        for name in ("terminal_weights", "state_weights"):
            weights = getattr(self, name)
            if weights is not None and len(weights) != self.n_states:
                raise InvalidParameterError(f"{name} needs one weight per state")

    def scenarios(self, delta: float) -> FloatArray:
        """The tree's offsets: every combination of ``{0, -Δ, +Δ}`` per offset component (the
        nominal ``0`` first); one zero offset when ``Δ`` is 0. Shape ``(S, len(offset_index))``."""
        values = (0.0, -float(delta), float(delta)) if delta > 0 else (0.0,)
        return np.array(list(itertools.product(values, repeat=len(self.offset_index))))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (the dynamics by name)."""
        return {k: getattr(self, k) for k in (
            "name", "position_index", "offset_index", "goal", "obstacle_center",
            "obstacle_radius", "margin", "lower", "upper", "t_step", "horizon", "elements",
            "terminal_weights", "state_weights", "input_weight")}


def _true_position(scene: NMPCScene, x: Any, p: Any) -> list[Any]:
    """The scenario's true position: the observed-frame position plus the offset."""
    return [x[i] + (p[scene.offset_index.index(i)] if i in scene.offset_index else 0.0)
            for i in scene.position_index]


def _configure(mpc: Any, scene: NMPCScene) -> None:
    """Horizon, discretisation, robust horizon 1, quiet IPOPT, lean history."""
    s = mpc.settings
    s.n_horizon = int(scene.horizon)
    s.t_step = float(scene.t_step)
    s.n_robust = 1
    s.collocation_deg = 2
    s.collocation_ni = int(scene.elements)
    s.nl_cons_check_colloc_points = True
    s.store_full_solution = False
    s.store_lagr_multiplier = False
    s.store_solver_stats = []
    s.nlpsol_opts.update({"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                          "error_on_fail": False})


def build_mpc(scene: NMPCScene, delta: float) -> Any:
    """The do-mpc ``MPC`` of ``scene`` with the scenario tree of bound ``delta`` (set up).

    Raises
    ------
    MissingExtraError
        do-mpc / CasADi absent.
    """
    do_mpc, ca = import_do_mpc()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # CasADi 3.8 on do-mpc's numpy calls
        model = do_mpc.model.Model("continuous")
        xs = model.set_variable("_x", "x", shape=(scene.n_states, 1))
        us = model.set_variable("_u", "u", shape=(scene.n_inputs, 1))
        model.set_variable("_p", "p", shape=(len(scene.offset_index), 1))
        model.set_rhs("x", scene.dynamics(ca, xs, us))
        model.setup()
        x, p = model.x["x"], model.p["p"]
        pos = _true_position(scene, x, p)
        err = sum((r - g) ** 2 for r, g in zip(pos, scene.goal, strict=True))
        dist = ca.sqrt(sum((r - c) ** 2 for r, c in zip(pos, scene.obstacle_center,
                                                         strict=True)) + 1e-12)
        mpc = do_mpc.controller.MPC(model)
        _configure(mpc, scene)
        terminal = sum(w * x[i] ** 2 for i, w in enumerate(scene.terminal_weights) if w)
        stage = sum(w * x[i] ** 2 for i, w in enumerate(scene.state_weights or ()) if w)
        mpc.set_objective(lterm=err + stage, mterm=err + terminal)
        mpc.set_rterm(u=np.full(scene.n_inputs, float(scene.input_weight)))
        mpc.bounds["lower", "_u", "u"] = np.asarray(scene.lower, dtype=float)
        mpc.bounds["upper", "_u", "u"] = np.asarray(scene.upper, dtype=float)
        mpc.set_nl_cons("obstacle", scene.obstacle_radius + scene.margin - dist, ub=0.0)
        offsets = scene.scenarios(delta)
        template = mpc.get_p_template(len(offsets))
        for i, offset in enumerate(offsets):
            template["_p", i] = offset
        mpc.set_p_fun(lambda _t: template)
        mpc.setup()
    return mpc


@dataclass(frozen=True)
class NMPCStep:
    """One decision of :class:`NMPCController`: the applied input and what happened.

    ``status`` is ``"optimal"`` (IPOPT succeeded), ``"solver_error"`` (it did not, raised, or
    returned a non-finite input) or ``"observation_nan"``; on either of the last two ``u`` is
    the previous input held (``failed``).
    """

    u: FloatArray
    wall_time_s: float
    solve_time_s: float
    iterations: int
    status: Literal["optimal", "solver_error", "observation_nan"]
    details: dict[str, Any]

    @property
    def failed(self) -> bool:
        """The previous input was held."""
        return self.status != "optimal"


class NMPCController:
    """The robust multi-stage NMPC of ``scene`` with tree bound ``delta``, one decision a call.

    Parameters
    ----------
    scene : NMPCScene
    delta : float
        Bound Δ of the observation error (the tree's offsets).
    initial_u : array_like, optional
        The input held before the first decision and after a first failure (default zero).

    Raises
    ------
    MissingExtraError
        do-mpc / CasADi absent.
    InvalidParameterError
        A negative ``delta``; ``initial_u`` of the wrong length
        (:class:`~robust_myopic.errors.DimensionError`).
    """

    def __init__(self, scene: NMPCScene, delta: float,
                 initial_u: ArrayLike | None = None) -> None:
        _, self._ca = import_do_mpc()
        start = time.perf_counter()
        self.scene = scene
        self.delta = positive_float(delta, "delta", allow_zero=True)
        self.mpc = build_mpc(scene, self.delta)
        self.setup_s = time.perf_counter() - start
        self.previous = (np.zeros(scene.n_inputs) if initial_u is None
                         else as_vector(initial_u, "initial_u", scene.n_inputs).copy())
        self._src, self._dst = self._branch_map()
        self._started = False
        self._good: Any = None

    def _branch_map(self) -> tuple[np.ndarray, np.ndarray]:
        """Flat indices of the nominal branch's states and inputs and of every other branch's."""
        f, n_s = self.mpc.opt_x.f, len(self.scene.scenarios(self.delta))
        src: list[int] = []
        dst: list[int] = []
        for name, steps in (("_x", self.scene.horizon + 1), ("_u", self.scene.horizon)):
            for k, s in itertools.product(range(steps), range(1, n_s)):
                src.extend(np.ravel(f[name, k, 0]).tolist())
                dst.extend(np.ravel(f[name, k, s]).tolist())
        return np.array(src, dtype=int), np.array(dst, dtype=int)

    def _guess(self, y: FloatArray) -> None:
        """The initial guess: flat at ``y`` first, then the previous solution aligned."""
        mpc = self.mpc
        if not self._started:
            mpc.x0 = y
            mpc.u0 = self.previous
            mpc.set_initial_guess()
            self._started = True
        elif self._src.size:
            v = np.array(mpc.opt_x_num.cat.full()).ravel()
            v[self._dst] = v[self._src]
            mpc.opt_x_num.master = self._ca.DM(v)
        self._good = np.array(mpc.opt_x_num.cat.full()).ravel()

    def decide(self, y: FloatArray) -> NMPCStep:
        """The input for observed state ``y`` (held previous input on any failure)."""
        start = time.perf_counter()
        observed = np.asarray(y, dtype=float)
        if not np.all(np.isfinite(observed)):
            return self._fallback(start, 0.0, 0, {"return_status": "not solved"},
                                  "observation_nan")
        self._guess(observed)
        try:
            u = np.asarray(self.mpc.make_step(observed), dtype=float).ravel()
            stats = dict(self.mpc.solver_stats)
        except (RuntimeError, ValueError) as exc:  # a CasADi error inside the solve
            return self._fallback(start, 0.0, 0, {"return_status": f"exception: {exc}"})
        status = str(stats.get("return_status", "unknown"))
        solve = float(stats.get("t_wall_total", np.nan))
        solve = solve if np.isfinite(solve) else 0.0
        iters = int(stats.get("iter_count", 0))
        if not stats.get("success", False) or not np.all(np.isfinite(u)):
            return self._fallback(start, solve, iters, {"return_status": status})
        u = np.clip(u, self.scene.lower, self.scene.upper)
        self.previous = u
        return NMPCStep(u, time.perf_counter() - start, solve, iters, "optimal",
                        {"return_status": status})

    def _fallback(self, start: float, solve: float, iters: int, details: dict[str, Any],
                  status: Literal["solver_error", "observation_nan"] = "solver_error"
                  ) -> NMPCStep:
        """Hold the previous input; the next solve starts from the last good guess."""
        if self._good is not None:
            self.mpc.opt_x_num.master = self._ca.DM(self._good)
        self.mpc.u0 = self.previous
        return NMPCStep(self.previous.copy(), time.perf_counter() - start, solve, iters, status,
                        details)
