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
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_vector, positive_int
from ..controller import MyopicController
from ..decision import Decision
from ..errors import DimensionError, NonFiniteError, RobustMyopicError
from ..obstacles import Obstacle
from .observation import ObservationModel, PerfectObservation
from .plant.systems import Plant
from .record import CycleRecord, RunRecord

__all__ = ["Surface", "path_clearance", "run_closed_loop"]


class Surface(Protocol):
    """A surface the true path can touch down on."""

    def first_intersection(
        self, start: FloatArray, end: FloatArray
    ) -> tuple[int | None, float, FloatArray | None]:
        """First segment crossing: (index, parameter in [0, 1], point) or (None, nan, None)."""
        ...


def _fallback_decision(controller: MyopicController, status: str, reason: str) -> Decision:
    """A decision that keeps the previous input (``fallback="previous"``)."""
    return Decision(u=controller.base.copy(), value=-np.inf, lower_bound=-np.inf, status=status,
                    formulation=controller.formulation, fallback="previous",
                    details={"error": reason})


def path_clearance(obstacle: Obstacle | None, positions: FloatArray) -> tuple[float, int | None]:
    """Minimum signed distance of a polyline to the obstacle, and the first entering segment.

    Returns ``(min_clearance, index)`` where ``index`` is the first segment
    whose minimum distance is ``<= 0`` (None if the path stays outside).
    """
    if obstacle is None or positions.shape[0] == 0:
        return float("inf"), None
    if positions.shape[0] == 1:
        d = obstacle.signed_distance(positions)
        return float(d[0]), (0 if d[0] <= 0 else None)
    seg = obstacle.segment_distance(positions[:-1], positions[1:])
    hits = np.flatnonzero(seg <= 0.0)
    return float(seg.min()), (int(hits[0]) if hits.size else None)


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
    on_cycle: Callable[[MyopicController, Decision], None] | None = None,
    surface: Surface | None = None,
    on_truth: Callable[[MyopicController, Decision, FloatArray], None] | None = None,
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
        State indices of the position (for metrics).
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
        Called as ``on_cycle(controller, decision)`` after every decision (the
        controller's ``last_problem`` is that decision's problem).
    surface : Surface, optional
        Body surface (e.g. a :class:`~robust_myopic.sim.plant.shape.ShapeModel`):
        the run ends when the true path crosses it (``status="landed"``), and
        ``landing_error`` is the distance from the touchdown point to ``target``.
    on_truth : callable, optional
        Like ``on_cycle`` with the true state at the decision as third argument
        (for studies that need the truth, e.g. the Theorem 1 check).

    Returns
    -------
    RunRecord
    """
    start = time.perf_counter()
    n_cycles = positive_int(cycles, "cycles")
    steps = positive_int(fine_steps, "fine_steps")
    x = as_vector(x0, "x0", plant.n_states)
    if plant.n_inputs != controller.n_inputs:
        raise DimensionError(
            f"plant has {plant.n_inputs} inputs but the controller has {controller.n_inputs}"
        )
    pos = [int(i) for i in position_index]
    goal = as_vector(target, "target", len(pos))
    model = observation if observation is not None else PerfectObservation(plant.n_states)
    model.reset()
    labels = dict(labels or {})
    eps = controller.eps

    t = 0.0
    times: list[float] = [0.0]
    states: list[FloatArray] = [x.copy()]
    y, e = model.observe(t, x)
    obs_t: list[float] = [t]
    obs_y: list[FloatArray] = [y]
    obs_e: list[FloatArray] = [e]
    records: list[CycleRecord] = []
    status = "completed"
    touchdown: FloatArray | None = None
    for _ in range(n_cycles):
        inputs = controller.probe_inputs()
        cycle_obs = [obs_y[-1]]
        for u in inputs:
            try:
                path = plant.propagate(x, u, eps, steps)
            except NonFiniteError:
                status = "simulator_nan"
                break
            seg_times = t + np.arange(1, steps + 1) * (eps / steps)
            if surface is not None:
                index, frac, point = surface.first_intersection(path[:-1, pos], path[1:, pos])
                if index is not None and point is not None:
                    # keep the path up to the touchdown point (state interpolated)
                    times.extend(seg_times[:index].tolist())
                    states.extend(path[1 : index + 1])
                    times.append(float(t + (index + frac) * eps / steps))
                    states.append(path[index] + frac * (path[index + 1] - path[index]))
                    touchdown = point
                    status = "landed"
                    break
            times.extend(seg_times.tolist())
            states.extend(path[1:])
            if stop_on_collision and obstacle is not None:
                _, hit = path_clearance(obstacle, path[:, pos])
                if hit is not None:
                    status = "collided"
                    break
            x = path[-1].copy()
            t += eps
            y, e = model.observe(t, x)
            obs_t.append(t)
            obs_y.append(y)
            obs_e.append(e)
            cycle_obs.append(y)
        if status != "completed":
            break
        observed = np.array(cycle_obs)
        if np.all(np.isfinite(observed)):
            try:
                decision = controller.update(observed)
            except RobustMyopicError as exc:
                decision = _fallback_decision(controller, "decision_error", str(exc))
        else:
            # a sensor fault: keep the previous input for the next cycle (documented fallback)
            decision = _fallback_decision(controller, "observation_nan",
                                          "non-finite observation in this cycle")
        if on_cycle is not None:
            on_cycle(controller, decision)
        if on_truth is not None:
            on_truth(controller, decision, x.copy())
        records.append(
            CycleRecord(
                t=t, probe_inputs=inputs, u=controller.base.copy(), value=decision.value,
                lower_bound=decision.lower_bound, status=decision.status,
                fallback=decision.fallback, wall_time_s=decision.wall_time_s,
                solve_time_s=decision.solve_time_s, compile_time_s=decision.compile_time_s,
                iterations=decision.iterations, exhaustive=decision.exhaustive,
                details=decision.details,
            )
        )
    T = np.array(times)
    X = np.array(states)
    clearance, hit = path_clearance(obstacle, X[:, pos])
    collided = hit is not None
    if collided and status in ("completed", "landed") and stop_on_collision:
        status = "collided"
    landing_error = None
    if touchdown is not None:
        landing_error = float(np.linalg.norm(touchdown - goal))
    return RunRecord(
        scenario=str(labels.get("scenario", "custom")),
        controller=str(labels.get("controller", controller.mode)),
        formulation=str(labels.get("formulation", controller.formulation)),
        error_model=str(labels.get("error_model", model.name)),
        error=labels.get("error"),
        delta=labels.get("delta"),
        times=T,
        states=X,
        obs_times=np.array(obs_t),
        observations=np.array(obs_y),
        obs_errors=np.array(obs_e),
        position_index=pos,
        target=goal,
        obstacle=None if obstacle is None else obstacle.to_dict(),
        cycles=records,
        collided=collided,
        first_collision_time=None if hit is None else float(T[hit]),
        min_clearance=clearance,
        final_distance=float(np.linalg.norm(X[-1, pos] - goal)),
        landing_error=landing_error,
        status=status,
        wall_time_s=time.perf_counter() - start,
        parameters={**labels.get("parameters", {}), "observation": model.to_dict()},
    )
