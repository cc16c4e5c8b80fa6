"""Run records: the interface between simulation and everything that reads results.

A :class:`RunRecord` holds one closed-loop run: the fine-resolution true path,
the observations, each cycle's decision, and the safety/accuracy metrics.
Plotting, summary files and campaigns read only records. Records save to JSON
(metadata, metrics, per-cycle decisions) and NPZ (arrays), both atomically.

Summary fields (the ``runs`` rows of ``summary.json``; a public contract):

============================  ===============================================
``scenario``                  scenario name
``controller``                ``"nominal"`` or ``"robust"``
``formulation``               registry name of the formulation
``error_model``               observation-error model name
``error``                     size ``e`` of the observation error (m) or null
``delta``                     bound Δ given to the robust controller (m) or null
``delta_covers_error``        robust run whose realised observation errors lie
                              in the controller's uncertainty set in every cycle
                              (computed from the set and the recorded errors, the
                              condition of the paper's guarantee); false when a
                              cycle's errors leave it; null for nominal runs
``collided``                  the true vehicle (the position point, or the ball of
                              the run's footprint radius about it) entered the
                              obstacle (bool)
``first_collision_time_s``    time of first entry (s) or null
``min_clearance``             min signed distance of the true vehicle to B (m): of
                              the path, minus the footprint radius
                              (``parameters["footprint"]``)
``state_constraint_min_slack`` least ``b - a·x`` of the state constraints over the
                              true path (their units) or null without any
``state_violated``            the true path violated a state constraint (bool) or
                              null without any
``final_distance``            distance of the final true position to target (m)
``landing_error``             landing error (m) or null when not a landing
``landed``                    the true path touched down on the body (bool);
                              null when the run has no landing surface
``time_to_land_s``            time of touchdown (s) or null when not landed
``cycles``                    number of decisions
``fallback_cycles``           decisions where a fallback input was applied
``infeasible_cycles``         decisions with no input satisfying the constraints
``solve_time_median_s``       median wall time of a decision (s)
``solve_time_p95_s``          95th percentile of that time (s)
``wall_time_s``               wall time of the whole run (s)
``status``                    ``"completed"``, ``"collided"`` or a fault status
============================  ===============================================
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_json, atomic_write_npz, json_ready
from .._validate import FloatArray
from ..certificate import CertifiedSet
from ..decision import Decision
from .record_arrays import certificate_arrays, certificates

__all__ = ["CycleRecord", "RunRecord", "delta_covers_error", "load_run"]


def delta_covers_error(controller: str, error: float | None, delta: float | None) -> bool | None:
    """Whether the *labels* of a robust run say its bound covers the error (Δ >= e); None for
    a nominal run or an unknown bound.

    A statement about the labels only, used before a run to warn; a run's summary field
    ``delta_covers_error`` is computed from the set and the realised errors instead
    (:attr:`RunRecord.delta_covers_error`).
    """
    if controller != "robust" or error is None or delta is None:
        return None
    return bool(delta >= error)


@dataclass
class CycleRecord:
    """One decision of a run."""

    t: float
    probe_inputs: FloatArray
    u: FloatArray
    value: float
    lower_bound: float
    status: str
    fallback: str | None
    wall_time_s: float
    solve_time_s: float
    compile_time_s: float
    iterations: int
    exhaustive: dict[str, bool] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)
    #: The certified sets of the decision's check points at the applied input (None when no
    #: problem was built this cycle or it has no check point).
    certificate: CertifiedSet | None = None
    #: Whether the cycle's realised observation errors lie in the controller's uncertainty
    #: set (``{0}`` for a nominal controller); None when unknown.
    errors_in_set: bool | None = None
    #: With memory (``MyopicController(memory=True)``): the consistent set's status and widths
    #: before and after the intersection (:meth:`robust_myopic.memory.ConsistentSet.summary`).
    consistent_set: dict[str, Any] | None = None

    @classmethod
    def from_decision(
        cls, decision: Decision, t: float, probe_inputs: FloatArray, applied: FloatArray
    ) -> CycleRecord:
        """The record of ``decision`` taken at time ``t``; ``applied`` is the input that was
        applied (the decision's input clipped to the decision set, or the previous one)."""
        return cls(
            t=t, probe_inputs=probe_inputs, u=np.array(applied, dtype=float, copy=True),
            value=decision.value, lower_bound=decision.lower_bound, status=decision.status,
            fallback=decision.fallback, wall_time_s=decision.wall_time_s,
            solve_time_s=decision.solve_time_s, compile_time_s=decision.compile_time_s,
            iterations=decision.iterations, exhaustive=dict(decision.exhaustive),
            details=dict(decision.details),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return json_ready(
            {
                "t": self.t,
                "probe_inputs": self.probe_inputs,
                "u": self.u,
                "value": self.value,
                "lower_bound": self.lower_bound,
                "status": self.status,
                "fallback": self.fallback,
                "wall_time_s": self.wall_time_s,
                "solve_time_s": self.solve_time_s,
                "compile_time_s": self.compile_time_s,
                "iterations": self.iterations,
                "exhaustive": self.exhaustive,
                "details": self.details,
                "errors_in_set": self.errors_in_set,
                "consistent_set": self.consistent_set,
                "certificate": None if self.certificate is None else self.certificate.summary(),
            }
        )


@dataclass
class RunRecord:
    """One closed-loop run.

    Attributes
    ----------
    scenario, controller, formulation : str
    error_model : str
    error, delta : float or None
        Size of the observation error and the bound given to the controller.
    times : ndarray, shape (F,)
        Fine-resolution times of the true path.
    states : ndarray, shape (F, n)
        True states at ``times``.
    obs_times : ndarray, shape (O,)
    observations : ndarray, shape (O, n)
        Observed states.
    obs_errors : ndarray, shape (O, n)
        Realised observation errors (``observations - true``).
    position_index : list of int
        State indices of the position.
    target : ndarray
    obstacle : dict or None
        Obstacle description (:meth:`Obstacle.to_dict`).
    cycles : list of CycleRecord
    collided : bool
    first_collision_time : float or None
    min_clearance : float
    final_distance : float
    landing_error : float or None
    status : str
    wall_time_s : float
    parameters : dict
    landing : bool
        The run had a landing surface (a run that never touches down within
        its budget has ``landed = False``: a failure to report, not a success).
    """

    scenario: str
    controller: str
    formulation: str
    error_model: str
    error: float | None
    delta: float | None
    times: FloatArray
    states: FloatArray
    obs_times: FloatArray
    observations: FloatArray
    obs_errors: FloatArray
    position_index: list[int]
    target: FloatArray
    obstacle: dict[str, Any] | None
    cycles: list[CycleRecord]
    collided: bool
    first_collision_time: float | None
    min_clearance: float
    final_distance: float
    landing_error: float | None
    status: str
    wall_time_s: float
    parameters: dict[str, Any] = field(default_factory=dict)
    landing: bool = False
    #: The audit's summary fields (``audit_*``, ``truth_inside``), set by the studies side
    #: (:func:`robust_myopic.studies.audit.audit_run`) and added to :meth:`summary`.
    audit: dict[str, Any] | None = None
    #: Least slack ``b - a·x`` of the goodness's state constraints over the recorded true
    #: states (None without state constraints; negative: the truth violated one).
    state_min_slack: float | None = None
    #: With the controller's output map: the true outputs ``h(x)`` at ``times`` (``(F, p)``)
    #: and ``h`` of the observations (``(O, p)``); ``position_index`` indexes them.
    outputs: FloatArray | None = None
    observed_outputs: FloatArray | None = None

    @property
    def positions(self) -> FloatArray:
        """True positions along the fine path, shape ``(F, dim)``."""
        return (self.states if self.outputs is None else self.outputs)[:, self.position_index]

    @property
    def observed_positions(self) -> FloatArray:
        """Observed positions, shape ``(O, dim)``."""
        seen = self.observations if self.observed_outputs is None else self.observed_outputs
        return seen[:, self.position_index]

    @property
    def delta_covers_error(self) -> bool | None:
        """Whether every cycle's realised observation errors lie in the robust controller's
        uncertainty set (computed per cycle by the simulator from the set and the errors);
        None for a nominal run or when no cycle recorded it."""
        if self.controller != "robust":
            return None
        known = [c.errors_in_set for c in self.cycles if c.errors_in_set is not None]
        return bool(all(known)) if known else None

    def decision_times(self) -> FloatArray:
        """Wall time of each decision (s)."""
        return np.array([c.wall_time_s for c in self.cycles])

    def summary(self) -> dict[str, Any]:
        """The summary row (fields documented in this module)."""
        wall = self.decision_times()
        return json_ready(
            {
                "scenario": self.scenario,
                "controller": self.controller,
                "formulation": self.formulation,
                "error_model": self.error_model,
                "error": self.error,
                "delta": self.delta,
                "delta_covers_error": self.delta_covers_error,
                "collided": bool(self.collided),
                "first_collision_time_s": self.first_collision_time,
                "min_clearance": float(self.min_clearance),
                "final_distance": float(self.final_distance),
                "landing_error": self.landing_error,
                "landed": (self.status == "landed") if self.landing else None,
                "time_to_land_s": (float(self.times[-1]) if self.status == "landed"
                                   and self.times.size else None),
                "cycles": len(self.cycles),
                "fallback_cycles": int(sum(c.fallback is not None for c in self.cycles)),
                "infeasible_cycles": int(sum(c.status == "infeasible" for c in self.cycles)),
                "solve_time_median_s": float(np.median(wall)) if wall.size else None,
                "solve_time_p95_s": float(np.percentile(wall, 95)) if wall.size else None,
                "wall_time_s": float(self.wall_time_s),
                "status": self.status,
                "state_constraint_min_slack": self.state_min_slack,
                "state_violated": (None if self.state_min_slack is None
                                   else bool(self.state_min_slack < 0.0)),
                **self._memory_summary(),
                **(self.audit or {}),
            }
        )

    def _memory_summary(self) -> dict[str, Any]:
        """``memory_cycles`` (cycles whose set was intersected with a carried one),
        ``memory_empty_cycles`` (intersections found empty) and ``memory_width_ratio_mean``
        (mean over cycles of the latest sample's total width after / before);
        ``model_memory_cycles`` / ``model_memory_failed_cycles`` (cycles whose model was
        identified over the window / found empty or unbounded); None without memory."""
        sets = [c.consistent_set for c in self.cycles if c.consistent_set]
        models: list[dict[str, Any]] = [s["model_set"] for s in sets if s.get("model_set")]
        window = {"model_memory_cycles": sum(m["status"] == "identified" for m in models)
                  if models else None,
                  "model_memory_failed_cycles": sum(m["status"] != "identified" for m in models)
                  if models else None}
        if not sets:
            return {"memory_cycles": None, "memory_empty_cycles": None,
                    "memory_width_ratio_mean": None, **window}
        ratios = [sum(s["width_after"]) / sum(s["width_before"]) for s in sets
                  if s["status"] == "intersected" and sum(s["width_before"]) > 0]
        return {"memory_cycles": sum(s["status"] == "intersected" for s in sets),
                "memory_empty_cycles": sum(s["status"] == "empty" for s in sets),
                "memory_width_ratio_mean": float(np.mean(ratios)) if ratios else None,
                **window}

    def to_dict(self) -> dict[str, Any]:
        """Everything but the arrays (those go to the NPZ)."""
        return json_ready(
            {
                "summary": self.summary(),
                "position_index": self.position_index,
                "target": self.target,
                "obstacle": self.obstacle,
                "parameters": self.parameters,
                "cycles": [c.to_dict() for c in self.cycles],
            }
        )

    def save(self, directory: str | Path, stem: str) -> tuple[Path, Path]:
        """Write ``stem.json`` and ``stem.npz`` atomically into ``directory``."""
        folder = Path(directory)
        js = atomic_write_json(folder / f"{stem}.json", self.to_dict())
        npz = atomic_write_npz(
            folder / f"{stem}.npz",
            {
                "times": self.times,
                "states": self.states,
                "obs_times": self.obs_times,
                "observations": self.observations,
                "obs_errors": self.obs_errors,
                "decision_u": np.array([c.u for c in self.cycles]).reshape(len(self.cycles), -1),
                **({} if self.outputs is None else {"outputs": self.outputs}),
                **({} if self.observed_outputs is None
                   else {"observed_outputs": self.observed_outputs}),
                **certificate_arrays(self.cycles),
            },
        )
        return js, npz


def load_run(directory: str | Path, stem: str) -> RunRecord:
    """Load a run saved by :meth:`RunRecord.save`."""
    folder = Path(directory)
    meta = json.loads((folder / f"{stem}.json").read_text())
    arrays = np.load(folder / f"{stem}.npz")
    s = meta["summary"]
    cycles = [
        CycleRecord(
            t=c["t"], probe_inputs=np.array(c["probe_inputs"]), u=np.array(c["u"]),
            value=-np.inf if c["value"] is None else c["value"],
            lower_bound=-np.inf if c["lower_bound"] is None else c["lower_bound"],
            status=c["status"], fallback=c["fallback"], wall_time_s=c["wall_time_s"],
            solve_time_s=c["solve_time_s"], compile_time_s=c["compile_time_s"],
            iterations=c["iterations"], exhaustive=c["exhaustive"], details=c["details"],
            certificate=cert, errors_in_set=c.get("errors_in_set"),
            consistent_set=c.get("consistent_set"),
        )
        for c, cert in zip(meta["cycles"], certificates(arrays, meta["cycles"]), strict=True)
    ]
    return RunRecord(
        scenario=s["scenario"], controller=s["controller"], formulation=s["formulation"],
        error_model=s["error_model"], error=s["error"], delta=s["delta"],
        times=arrays["times"], states=arrays["states"], obs_times=arrays["obs_times"],
        observations=arrays["observations"], obs_errors=arrays["obs_errors"],
        position_index=list(meta["position_index"]), target=np.array(meta["target"]),
        obstacle=meta["obstacle"], cycles=cycles, collided=s["collided"],
        first_collision_time=s["first_collision_time_s"], min_clearance=s["min_clearance"],
        final_distance=s["final_distance"], landing_error=s["landing_error"],
        status=s["status"], wall_time_s=s["wall_time_s"], parameters=meta["parameters"],
        landing=s.get("landed") is not None,
        state_min_slack=s.get("state_constraint_min_slack"),
        outputs=arrays["outputs"] if "outputs" in arrays else None,
        observed_outputs=arrays["observed_outputs"] if "observed_outputs" in arrays else None,
        audit={k: v for k, v in s.items() if k.startswith("audit_") or k == "truth_inside"}
        or None,
    )
