"""The NMPC's closed loop on the true plant, recorded as a :class:`~robust_myopic.sim.record.
RunRecord` (the NMPC side of ``robust-myopic compare``).

It mirrors the simulator's loop (:func:`robust_myopic.sim.simulate.run_closed_loop`) so that
both controllers meet the same truth and the same errors: the cycle is ``m + 1`` intervals of
``ε``; the plant is propagated exactly (``fine_steps`` recorded states per interval) and
observed at the start and at the end of every interval, so the ``j``-th observation has the
same time and, for an error model whose draws do not depend on the path (constant, uniform,
random walk), the same error as the robust-myopic run's ``j``-th; the NMPC decides at the
start of each cycle from the latest observation and holds its input for the cycle. The
collision judge, the clearance and the final distance are the simulator's
(:func:`~robust_myopic.sim.simulate.path_clearance` on the fine true path).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_vector, positive_float, positive_int
from ..errors import InvalidParameterError, NonFiniteError
from ..obstacles import Obstacle
from ..sim.observation import ObservationModel
from ..sim.plant.systems import Plant
from ..sim.record import CycleRecord, RunRecord
from ..sim.simulate import Trace, path_clearance
from .nmpc import NMPCController, NMPCStep

__all__ = ["NMPC_FORMULATION", "run_nmpc"]

#: The record's ``formulation`` of an NMPC run (the program solved; the solver is IPOPT).
NMPC_FORMULATION = "multi-stage-nmpc"


def _cycle(step: NMPCStep, t: float, intervals: int) -> CycleRecord:
    """The record of one NMPC decision (no goodness value is certified: ``-inf``)."""
    return CycleRecord(
        t=t, probe_inputs=np.tile(step.u, (intervals, 1)), u=step.u.copy(), value=-np.inf,
        lower_bound=-np.inf, status=step.status,
        fallback="previous" if step.failed else None, wall_time_s=step.wall_time_s,
        solve_time_s=step.solve_time_s, compile_time_s=0.0, iterations=step.iterations,
        details=dict(step.details))


def _hold(plant: Plant, x: FloatArray, u: FloatArray, t: float, eps: float, intervals: int,
          fine_steps: int, model: ObservationModel, trace: Trace
          ) -> tuple[bool, FloatArray, float, FloatArray]:
    """Hold ``u`` for ``intervals`` intervals of ``eps``: ``(ok, x, t, latest observation)``;
    ``ok`` is False when the plant could not be integrated."""
    y = trace.obs_y[-1]
    for _ in range(intervals):
        try:
            path = plant.propagate(x, u, eps, fine_steps)
        except NonFiniteError:
            return False, x, t, y
        trace.times.extend((t + np.arange(1, fine_steps + 1) * (eps / fine_steps)).tolist())
        trace.states.extend(path[1:])
        x = path[-1].copy()
        t += eps
        y = trace.observe(model, t, x)
    return True, x, t, y


def run_nmpc(
    controller: NMPCController, plant: Plant, x0: ArrayLike, cycles: int, *, eps: float,
    position_index: Sequence[int], target: ArrayLike, obstacle: Obstacle,
    observation: ObservationModel, fine_steps: int = 16, labels: dict[str, Any] | None = None,
) -> RunRecord:
    """Simulate ``cycles`` decisions of the NMPC on the true ``plant``.

    Parameters
    ----------
    controller : NMPCController
        Its ``scene.t_step`` is one robust-myopic cycle, ``(m + 1) eps``.
    plant : Plant
        The truth (the same object type the robust-myopic run is simulated with).
    x0 : array_like
        True initial state.
    cycles : int
        Decisions (each held for one cycle).
    eps : float
        Seconds per interval; a cycle (``scene.t_step``) must be a whole number of them.
    position_index, target, obstacle
        As in :func:`~robust_myopic.sim.simulate.run_closed_loop` (the true obstacle judges).
    observation : ObservationModel
        The error model (reset here, as the simulator does).
    fine_steps : int
        Recorded true states per interval.
    labels : dict, optional
        ``scenario``, ``error``, ``delta``, ``parameters`` of the record.

    Returns
    -------
    RunRecord
        ``controller="do-mpc"``, ``formulation="multi-stage-nmpc"``; each cycle's record holds
        the decision's wall time (the guess and ``make_step``), IPOPT's time and iterations,
        and ``details["return_status"]``.
    """
    start = time.perf_counter()
    n_cycles, steps = positive_int(cycles, "cycles"), positive_int(fine_steps, "fine_steps")
    eps = positive_float(eps, "eps")
    intervals = round(controller.scene.t_step / eps)
    if intervals < 1 or abs(intervals * eps - controller.scene.t_step) > 1e-9 * intervals:
        raise InvalidParameterError(f"the NMPC's step {controller.scene.t_step:g} s must be a "
                                    f"whole number of intervals eps = {eps:g} s")
    x = as_vector(x0, "x0", plant.n_states)
    pos = [int(i) for i in position_index]
    goal = as_vector(target, "target", len(pos))
    observation.reset()
    trace = Trace(times=[0.0], states=[x.copy()])
    t, status, records = 0.0, "completed", []
    y = trace.observe(observation, t, x)
    for _ in range(n_cycles):
        step = controller.decide(y)
        records.append(_cycle(step, t, intervals))
        ok, x, t, y = _hold(plant, x, step.u, t, eps, intervals, steps, observation, trace)
        if not ok:
            status = "simulator_nan"
            break
    return _record(controller, trace, records, status, pos, goal, obstacle, observation,
                   dict(labels or {}), time.perf_counter() - start)


def _record(controller: NMPCController, trace: Trace, records: list[CycleRecord], status: str,
            pos: list[int], goal: FloatArray, obstacle: Obstacle, observation: ObservationModel,
            labels: dict[str, Any], elapsed: float) -> RunRecord:
    """The run's record, its metrics from the fine true path (the simulator's judge)."""
    T, X = np.array(trace.times), np.array(trace.states)
    clearance, hit = path_clearance(obstacle, X[:, pos])
    scene = controller.scene
    return RunRecord(
        scenario=str(labels.get("scenario", scene.name)), controller="do-mpc",
        formulation=NMPC_FORMULATION, error_model=observation.name, error=labels.get("error"),
        delta=labels.get("delta", controller.delta), times=T, states=X,
        obs_times=np.array(trace.obs_t), observations=np.array(trace.obs_y),
        obs_errors=np.array(trace.obs_e), position_index=pos, target=goal,
        obstacle=obstacle.to_dict(), cycles=records, collided=hit is not None,
        first_collision_time=None if hit is None else float(T[hit]),
        min_clearance=clearance, final_distance=float(np.linalg.norm(X[-1, pos] - goal)),
        landing_error=None, status=status, wall_time_s=elapsed,
        parameters={**labels.get("parameters", {}), "observation": observation.to_dict(),
                    "nmpc": scene.to_dict(), "setup_s": controller.setup_s,
                    "scenarios": controller.scene.scenarios(controller.delta).tolist(),
                    "input_set": {"lower": list(scene.lower), "upper": list(scene.upper)},
                    "footprint": 0.0},
    )
