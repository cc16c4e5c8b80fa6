"""Closed-loop simulation: plant → observation errors → controller → plant.

The simulator is the only place where the truth (the plant) and the
controller meet. It records the true path at fine resolution, detects
collisions on the true path *between* samples (exact minimum signed distance
along each fine segment), and returns a :class:`~robust_myopic.sim.record.RunRecord`.

Faults never escape as exceptions: a non-finite observation, or a package
error raised while deciding, makes that cycle keep the previous input
(``fallback="previous"``, status ``observation_nan`` / ``decision_error``,
counted in ``fallback_cycles``); a plant whose integration fails ends the run
with ``status="simulator_nan"``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_vector, positive_float, positive_int
from ..controller import MyopicController
from ..decision import Decision
from ..errors import DimensionError, NonFiniteError, RobustMyopicError
from ..geometry import Surface
from ..obstacles import Obstacle
from ..outputs import OutputMap
from .coverage import errors_in_set, warn_uncovered
from .observation import ObservationModel, PerfectObservation
from .plant.systems import Plant
from .record import CycleRecord, RunRecord

__all__ = ["CycleEvent", "Surface", "Trace", "errors_in_set", "path_clearance",
           "run_closed_loop"]


def path_clearance(obstacle: Obstacle | None, positions: FloatArray, footprint: float = 0.0
                   ) -> tuple[float, int | None]:
    """Minimum signed distance of a vehicle of radius ``footprint`` swept along a polyline to
    the obstacle, and the first segment it touches.

    Returns ``(min_clearance, index)``: the least distance of the polyline minus
    ``footprint``, and the first segment whose body clearance is ``<= 0`` (None if the body
    stays outside).
    """
    if obstacle is None or positions.shape[0] == 0:
        return float("inf"), None
    if positions.shape[0] == 1:
        d = obstacle.signed_distance(positions) - footprint
        return float(d[0]), (0 if d[0] <= 0 else None)
    seg = obstacle.segment_distance(positions[:-1], positions[1:]) - footprint
    hits = np.flatnonzero(seg <= 0.0)
    return float(seg.min()), (int(hits[0]) if hits.size else None)


@dataclass(frozen=True, eq=False)
class CycleEvent:
    """What the cycle callback of :func:`run_closed_loop` receives after every decision.

    Attributes
    ----------
    index : int
        Cycle number (0-based).
    t : float
        Time of the decision (s).
    controller : MyopicController
        The controller (its ``last_problem`` is this decision's problem).
    decision : Decision
        The decision.
    truth : ndarray
        The true state at the decision — for studies that need the truth (e.g.
        the Theorem 1 check); never shown to the controller.
    """

    index: int
    t: float
    controller: MyopicController
    decision: Decision
    truth: FloatArray


@dataclass
class Trace:
    """The fine true path and the observations of a run, as it is simulated (also by the
    comparison study's NMPC loop)."""

    times: list[float] = field(default_factory=list)
    states: list[FloatArray] = field(default_factory=list)
    obs_t: list[float] = field(default_factory=list)
    obs_y: list[FloatArray] = field(default_factory=list)
    obs_e: list[FloatArray] = field(default_factory=list)

    def observe(self, model: ObservationModel, t: float, x: FloatArray) -> FloatArray:
        """Observe the true state ``x`` at ``t``; returns the observation."""
        y, e = model.observe(t, x)
        self.obs_t.append(t)
        self.obs_y.append(y)
        self.obs_e.append(e)
        return y


@dataclass(frozen=True, eq=False)
class _Setup:
    """What does not change during a run."""

    plant: Plant
    model: ObservationModel
    steps: int
    pos: list[int]
    obstacle: Obstacle | None
    surface: Surface | None
    stop_on_collision: bool
    footprint: float = 0.0


def _probe_step(
    setup: _Setup, inputs: FloatArray, eps: float, x: FloatArray, t: float, trace: Trace,
) -> tuple[str, FloatArray, float, list[FloatArray], FloatArray | None]:
    """Apply the probe inputs for ``eps`` each: ``(status, x, t, observations, touchdown)``.

    ``status`` is ``"completed"`` unless the plant could not be integrated
    (``"simulator_nan"``), the path touched down on the surface (``"landed"``,
    the path kept up to the touchdown point) or entered the obstacle with
    ``stop_on_collision`` (``"collided"``).
    """
    steps, pos = setup.steps, setup.pos
    cycle_obs = [trace.obs_y[-1]]
    for u in inputs:
        try:
            path = setup.plant.propagate(x, u, eps, steps)
        except NonFiniteError:
            return "simulator_nan", x, t, cycle_obs, None
        seg_times = t + np.arange(1, steps + 1) * (eps / steps)
        if setup.surface is not None:
            index, frac, point = setup.surface.first_intersection(path[:-1, pos], path[1:, pos])
            if index is not None and point is not None:
                # keep the path up to the touchdown point (state interpolated)
                trace.times.extend(seg_times[:index].tolist())
                trace.states.extend(path[1 : index + 1])
                trace.times.append(float(t + (index + frac) * eps / steps))
                trace.states.append(path[index] + frac * (path[index + 1] - path[index]))
                return "landed", x, t, cycle_obs, point
        trace.times.extend(seg_times.tolist())
        trace.states.extend(path[1:])
        if setup.stop_on_collision and setup.obstacle is not None:
            _, hit = path_clearance(setup.obstacle, path[:, pos], setup.footprint)
            if hit is not None:
                return "collided", x, t, cycle_obs, None
        x = path[-1].copy()
        t += eps
        cycle_obs.append(trace.observe(setup.model, t, x))
    return "completed", x, t, cycle_obs, None


def _decide(controller: MyopicController, observed: FloatArray) -> Decision:
    """The controller's decision, or a recorded fallback (never an exception)."""
    if not np.all(np.isfinite(observed)):
        # a sensor fault: keep the previous input for the next cycle (documented fallback)
        controller.reset_memory()  # this cycle's samples never reach the carried set
        return Decision.keep_previous(controller.base, controller.formulation,
                                      "observation_nan", "non-finite observation in this cycle")
    try:
        return controller.update(observed)
    except RobustMyopicError as exc:
        return Decision.keep_previous(controller.base, controller.formulation,
                                      "decision_error", str(exc))


def run_closed_loop(
    plant: Plant,
    controller: MyopicController,
    x0: ArrayLike,
    cycles: int,
    *,
    position_index: Sequence[int],
    target: ArrayLike,
    obstacle: Obstacle | None = None,
    observation: ObservationModel | None = None,
    fine_steps: int = 16,
    stop_on_collision: bool = False,
    labels: dict[str, Any] | None = None,
    on_cycle: Callable[[CycleEvent], None] | None = None,
    surface: Surface | None = None,
    footprint: float | None = None,
) -> RunRecord:
    """Simulate ``cycles`` probing cycles of ``controller`` on ``plant``.

    Parameters
    ----------
    plant : Plant
        True dynamics.
    controller : MyopicController
    x0 : array_like, shape (n,)
        True initial state.
    cycles : int
        Number of probing cycles (each ``(m + 1) eps`` seconds).
    position_index : sequence of int
        State indices of the position (for metrics); with the controller's output map,
        indices of the output ``h(x)`` (the record then keeps ``outputs``, and the
        collision judge, ``final_distance`` and the state constraints read them).
    target : array_like
        Target position (for ``final_distance``).
    obstacle : Obstacle, optional
        True obstacle (collision detection and ``min_clearance``).
    observation : ObservationModel, optional
        Observation-error model (default perfect observations).
    fine_steps : int, optional
        Recorded true states per probe interval (default 16).
    stop_on_collision : bool, optional
        End the run when the true path enters the obstacle.
    labels : dict, optional
        ``scenario``, ``controller``, ``formulation``, ``error``, ``delta``,
        ``parameters`` for the record.
    on_cycle : callable, optional
        Called as ``on_cycle(event)`` with a :class:`CycleEvent` after every
        decision.
    surface : Surface, optional
        Body surface (e.g. a :class:`~robust_myopic.sim.plant.shape.ShapeModel`):
        the run ends when the true path crosses it (``status="landed"``), and
        ``landing_error`` is the distance from the touchdown point to ``target``.
    footprint : float, optional
        Radius (>= 0, m) of the true vehicle about the position point: the collision judge
        and ``min_clearance`` are the body's (the point's distance minus the radius).
        Default: the controller's ``goodness.footprint`` (0: a point).

    Returns
    -------
    RunRecord
        Each cycle records the certified set of its decision at the applied input
        (``certificate``) and whether its realised observation errors lie in the
        controller's set (``errors_in_set``); :func:`robust_myopic.studies.audit.audit_run`
        checks the truth against the certified sets.

    Warns
    -----
    GuaranteeWarning
        When the error model's bound is not inside the robust controller's set.
    """
    start = time.perf_counter()
    n_cycles = positive_int(cycles, "cycles")
    x = as_vector(x0, "x0", plant.n_states)
    pos = [int(i) for i in position_index]
    goal = as_vector(target, "target", len(pos))
    setup = _make_setup(plant, controller, observation, fine_steps, pos, obstacle, surface,
                        stop_on_collision, footprint)
    records, status, touchdown, trace = _loop(setup, controller, x, n_cycles, on_cycle)
    return _record(setup, controller, dict(labels or {}), trace, records, status, touchdown, goal,
                   time.perf_counter() - start)


def _make_setup(
    plant: Plant, controller: MyopicController, observation: ObservationModel | None,
    fine_steps: int, pos: list[int], obstacle: Obstacle | None, surface: Surface | None,
    stop_on_collision: bool, footprint: float | None,
) -> _Setup:
    """The run's fixed parts, checked (the error model reset, its coverage warned about)."""
    if plant.n_inputs != controller.n_inputs:
        raise DimensionError(
            f"plant has {plant.n_inputs} inputs but the controller has {controller.n_inputs}"
        )
    omap = controller.output_map
    if omap is not None and omap.n_states != plant.n_states:
        raise DimensionError(f"the controller's output map reads {omap.n_states} states but the "
                             f"plant has {plant.n_states}; give a map of the plant's state")
    model = observation if observation is not None else PerfectObservation(plant.n_states)
    warn_uncovered(controller, model, plant.n_states)
    model.reset()
    body = (controller.goodness.footprint if footprint is None
            else positive_float(footprint, "footprint", allow_zero=True))
    return _Setup(plant, model, positive_int(fine_steps, "fine_steps"), pos, obstacle, surface,
                  stop_on_collision, body)


def _loop(
    setup: _Setup, controller: MyopicController, x: FloatArray, n_cycles: int,
    on_cycle: Callable[[CycleEvent], None] | None,
) -> tuple[list[CycleRecord], str, FloatArray | None, Trace]:
    """The closed loop: probe, observe, decide, record — until the cycles or the run end."""
    model = setup.model
    t = 0.0
    trace = Trace(times=[0.0], states=[x.copy()])
    trace.observe(model, t, x)
    records: list[CycleRecord] = []
    status = "completed"
    touchdown: FloatArray | None = None
    for index in range(n_cycles):
        inputs = controller.probe_inputs()
        status, x, t, cycle_obs, touchdown = _probe_step(setup, inputs, controller.eps, x, t,
                                                         trace)
        if status != "completed":
            break
        before = controller.last_problem
        decision = _decide(controller, np.array(cycle_obs))
        if on_cycle is not None:
            on_cycle(CycleEvent(index, t, controller, decision, x.copy()))
        record = CycleRecord.from_decision(decision, t, inputs, controller.base)
        problem = controller.last_problem
        if problem is not None and problem is not before and problem.check_points.n_points:
            record.certificate = problem.certificate(controller.base)
        if problem is not before and controller.last_sets is not None:
            record.consistent_set = {**controller.last_sets.summary(),
                                     "carry_error": controller.memory_error}
        record.errors_in_set = errors_in_set(controller,
                                             np.array(trace.obs_e[-len(cycle_obs):]))
        records.append(record)
    return records, status, touchdown, trace


def _record(
    setup: _Setup, controller: MyopicController, labels: dict[str, Any], trace: Trace,
    records: list[CycleRecord], status: str, touchdown: FloatArray | None, goal: FloatArray,
    elapsed: float,
) -> RunRecord:
    """The :class:`RunRecord` of a finished run (metrics on the fine true path)."""
    pos = setup.pos
    T = np.array(trace.times)
    X = np.array(trace.states)
    omap = controller.output_map
    Y = X if omap is None else omap.outputs(X)  # what the positions and constraints are of
    clearance, hit = path_clearance(setup.obstacle, Y[:, pos], setup.footprint)
    collided = hit is not None
    if collided and status in ("completed", "landed") and setup.stop_on_collision:
        status = "collided"
    landing_error = None
    if touchdown is not None:
        landing_error = float(np.linalg.norm(touchdown - goal))
    return RunRecord(
        scenario=str(labels.get("scenario", "custom")),
        controller=str(labels.get("controller", controller.mode)),
        formulation=str(labels.get("formulation", controller.formulation)),
        error_model=str(labels.get("error_model", setup.model.name)),
        error=labels.get("error"),
        delta=labels.get("delta"),
        times=T,
        states=X,
        obs_times=np.array(trace.obs_t),
        observations=np.array(trace.obs_y),
        obs_errors=np.array(trace.obs_e),
        position_index=pos,
        target=goal,
        obstacle=None if setup.obstacle is None else setup.obstacle.to_dict(),
        cycles=records,
        collided=collided,
        first_collision_time=None if hit is None else float(T[hit]),
        min_clearance=clearance,
        final_distance=float(np.linalg.norm(Y[-1, pos] - goal)),
        landing_error=landing_error,
        landing=setup.surface is not None,
        state_min_slack=_state_min_slack(controller, Y),
        outputs=None if omap is None else Y,
        observed_outputs=None if omap is None else _observed_outputs(omap, trace.obs_y),
        status=status,
        wall_time_s=elapsed,
        parameters={**labels.get("parameters", {}), "observation": setup.model.to_dict(),
                    "input_set": controller.input_set.to_dict(), "footprint": setup.footprint,
                    "state_constraints": [c.to_dict()
                                          for c in controller.goodness.state_constraints],
                    "decision_set": controller.decision_set.to_dict(),
                    "rate_limit": (None if controller.rate_limit is None
                                   else controller.rate_limit.tolist()),
                    "fallback_radius": (None if controller.fallback_radius is None
                                        else controller.fallback_radius.tolist()),
                    "output_map": None if omap is None else omap.to_dict()},
    )


def _observed_outputs(omap: OutputMap, observed: list[FloatArray]) -> FloatArray:
    """``h`` of every finite observation (NaN rows where an observation was not finite)."""
    Y = np.full((len(observed), omap.n_outputs), np.nan)
    ok = [i for i, y in enumerate(observed) if np.all(np.isfinite(y))]
    if ok:
        Y[ok] = omap.outputs(np.array([observed[i] for i in ok]))
    return Y


def _state_min_slack(controller: MyopicController, states: FloatArray) -> float | None:
    """Least slack of the goodness's state constraints over the true states (None without)."""
    constraints = controller.goodness.state_constraints
    if not constraints or states.shape[0] == 0:
        return None
    return float(min(c.slack(states).min() for c in constraints))
