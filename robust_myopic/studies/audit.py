"""The audit: the truth against the set each decision was certified against.

A decision certifies its hard constraints for every point of
``S_k = {c_k(u) + E_k(u) z + ρ_k b : z in Z, ‖b‖ <= 1}`` (the record's
:class:`~robust_myopic.certificate.CertifiedSet`). The audit asks, per cycle of a
:class:`~robust_myopic.sim.record.RunRecord`:

* were the realised observation errors in the uncertainty set (``errors_in_set``, recorded
  by the simulator from the set and the errors);
* is the true position at every check time inside ``S_k`` — the distance from the true
  position to ``{c_k + E_k z : z in Z}`` (exact: 0 when a minimum-norm fit proves the point
  inside, else a bounded least-squares problem for box sets, a second-order cone program
  otherwise) against ``ρ_k``.

The *flown* check points (the path the next cycle flies) are audited against the recorded
true path (its states at the check times, or re-integrated with the plant from the last
recorded state before them under the same inputs when they fall between recorded
samples). The look-ahead point, the tube and the continuation are counterfactual (the base
input held, which the next decision replaces): they are audited only with the plant, by
re-integrating the truth from the true state at the decision under their schedule.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import lsq_linear

from .._validate import FloatArray
from ..certificate import CertifiedSet
from ..errors import InvalidParameterError
from ..outputs import OutputMap
from ..sim.plant.systems import Plant
from ..sim.record import RunRecord
from ..uncertainty import block_slices

__all__ = ["AUDIT_TOLERANCE", "CycleAudit", "RunAudit", "audit_run", "set_distance",
           "set_distances"]

#: Distance (m) by which a true point may exceed ``ρ_k`` and still count as inside (the
#: integration and least-squares tolerances).
AUDIT_TOLERANCE = 1e-6


def set_distance(point: FloatArray, center: FloatArray, generators: FloatArray,
                 blocks: tuple[int, ...]) -> float:
    """Distance from ``point`` to ``{center + generators @ z : z in the unit-ball product}``."""
    rhs = np.asarray(point, dtype=float) - center
    K = generators.shape[1]
    if K == 0 or not np.any(generators):
        return float(np.linalg.norm(rhs))
    if all(b == 1 for b in blocks):
        fit = lsq_linear(generators, rhs, bounds=(-1.0, 1.0), method="bvls", tol=1e-14)
        return float(np.linalg.norm(generators @ fit.x - rhs))
    import cvxpy as cp

    z = cp.Variable(K)
    cons = [cp.norm(z[s], 2) <= 1 for s in block_slices(blocks)]
    prob = cp.Problem(cp.Minimize(cp.norm(generators @ z - rhs, 2)), cons)
    prob.solve(solver="CLARABEL")
    return float(np.linalg.norm(generators @ np.asarray(z.value) - rhs))


@dataclass
class CycleAudit:
    """The audit of one decision (distances in metres).

    ``flown_*`` concern the flown check points, ``other_*`` the look-ahead point, tube and
    continuation (None when not audited). ``excursion`` is the largest distance beyond the
    certified set (``distance - ρ``; <= 0 inside), ``distance`` the largest distance from
    the observation set alone (without ``ρ``), ``ratio`` the largest ``distance / ρ`` over
    the points with ``ρ > 0`` (how much of the model-error radius the truth used).
    """

    index: int
    t: float
    certified: bool
    errors_in_set: bool | None
    model_error_bounded: bool
    flown_points: int = 0
    flown_inside: bool | None = None
    flown_excursion: float | None = None
    flown_distance: float | None = None
    flown_ratio: float | None = None
    other_points: int = 0
    other_inside: bool | None = None
    other_excursion: float | None = None
    other_distance: float | None = None


def _max(values: list[float]) -> float | None:
    return float(max(values)) if values else None


@dataclass
class RunAudit:
    """The audit of a run: one :class:`CycleAudit` per cycle with a certified set."""

    cycles: list[CycleAudit] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """The run's audit fields (documented in ``docs/outputs.md``)."""
        flown = [c for c in self.cycles if c.flown_inside is not None]
        other = [c for c in self.cycles if c.other_inside is not None]
        out_flown = [c for c in flown if not c.flown_inside]
        return {
            "audit_cycles": len(flown),
            "audit_cycles_outside": len(out_flown),
            "audit_certified_cycles_outside": sum(c.certified for c in out_flown),
            "audit_inside_fraction": (1.0 - len(out_flown) / len(flown)) if flown else None,
            "audit_excursion_max_m": _max([c.flown_excursion for c in flown
                                           if c.flown_excursion is not None]),
            "audit_distance_max_m": _max([c.flown_distance for c in flown
                                          if c.flown_distance is not None]),
            "audit_radius_used_max": _max([c.flown_ratio for c in flown
                                           if c.flown_ratio is not None]),
            "audit_errors_outside_cycles": sum(c.errors_in_set is False for c in self.cycles),
            "audit_model_error_bounded": bool(self.cycles) and all(
                c.model_error_bounded for c in self.cycles),
            "audit_continuation_cycles": len(other),
            "audit_continuation_outside": sum(not c.other_inside for c in other),
            "audit_continuation_excursion_max_m": _max(
                [c.other_excursion for c in other if c.other_excursion is not None]),
            "truth_inside": (not out_flown) if flown else None,
        }

    def to_dict(self) -> dict[str, Any]:
        """Summary and per-cycle rows."""
        return {"summary": self.summary(), "cycles": [asdict(c) for c in self.cycles]}


def _integrate(plant: Plant, x: FloatArray, u: FloatArray, offsets: FloatArray,
               durations: FloatArray, times: FloatArray) -> FloatArray:
    """True states at ``times`` after ``x`` under ``u + offsets[j]`` held for ``durations[j]``."""
    ends = np.cumsum(durations)
    starts = ends - durations
    out = np.empty((times.size, x.size))
    state = np.asarray(x, dtype=float)
    for j in range(durations.size):
        inside = np.flatnonzero((times > starts[j] + 1e-12) & (times <= ends[j] + 1e-12))
        w = u + offsets[j]
        if inside.size:
            rel = times[inside] - starts[j]
            h = float(rel[0])
            steps = np.rint(rel / h)
            if np.allclose(steps * h, rel, atol=1e-9) and np.all(steps >= 1):
                path = plant.propagate(state, w, float(steps[-1] * h), int(steps[-1]))
                out[inside] = path[steps.astype(int)]
            else:
                out[inside] = [plant.propagate(state, w, float(r), 1)[-1] for r in rel]
        if inside.size and inside[-1] == times.size - 1 and ends[j] >= times[-1] - 1e-12:
            break
        state = plant.propagate(state, w, float(durations[j]), 1)[-1]
    return out


def _positions(record: RunRecord, states: FloatArray, output_map: OutputMap | None
               ) -> FloatArray:
    """The position rows of true ``states`` (through the output map when the run had one)."""
    rows = states if output_map is None else output_map.outputs(states)
    return rows[:, record.position_index]


def _flown_truth(record: RunRecord, cert: CertifiedSet, t0: float, plant: Plant | None,
                 output_map: OutputMap | None) -> tuple[np.ndarray, FloatArray]:
    """Indices of the flown points the recorded truth reaches and the true positions there."""
    idx = np.flatnonzero(cert.flown)
    absolute = t0 + cert.times[idx]
    reached = absolute <= record.times[-1] + 1e-9
    idx, absolute = idx[reached], absolute[reached]
    pos = np.empty((idx.size, len(record.position_index)))
    where = np.searchsorted(record.times, absolute - 1e-9)
    where = np.minimum(where, record.times.size - 1)
    exact = np.abs(record.times[where] - absolute) <= 1e-9
    pos[exact] = record.positions[where[exact]]
    if np.any(~exact):
        if plant is None:
            keep = exact
            return idx[keep], pos[keep]
        start = np.searchsorted(record.times, t0 - 1e-9)
        spec = int(cert.spec[idx[0]])
        states = _integrate(plant, record.states[start], cert.u, cert.offsets[spec],
                            cert.durations[spec], cert.times[idx[~exact]])
        pos[~exact] = _positions(record, states, output_map)
    return idx, pos


def set_distances(points: FloatArray, centers: FloatArray, generators: FloatArray,
                  blocks: tuple[int, ...]) -> FloatArray:
    """:func:`set_distance` of many points, each to its own set (shapes ``(P, d)``,
    ``(P, d)``, ``(P, d, K)``).

    A point whose minimum-norm fit ``z = G⁺ (p - c)`` lies in the unit-ball product and
    reaches it to 1e-12 is inside its set (distance 0: that ``z`` is the proof); every other
    point goes to :func:`set_distance`. The truth is inside in almost every audited cycle, so
    the batch replaces one bounded least-squares problem per point by one stacked
    pseudo-inverse.
    """
    pts = np.asarray(points, dtype=float)
    out = np.zeros(len(pts))
    if not len(pts):
        return out
    if generators.shape[-1] == 0:
        return np.linalg.norm(pts - centers, axis=1)
    rhs = pts - centers
    z = np.einsum("nkd,nd->nk", np.linalg.pinv(generators), rhs)
    resid = np.linalg.norm(np.einsum("ndk,nk->nd", generators, z) - rhs, axis=1)
    norms = np.stack([np.linalg.norm(z[:, s], axis=1) for s in block_slices(blocks)], axis=1)
    inside = np.all(norms <= 1.0, axis=1) & (resid <= 1e-12)
    for j in np.flatnonzero(~inside):
        out[j] = set_distance(pts[j], centers[j], generators[j], blocks)
    return out


def _distances(cert: CertifiedSet, idx: np.ndarray, truth: FloatArray) -> FloatArray:
    return set_distances(truth, cert.centers[idx], cert.generators[idx], cert.blocks)


def _audit_cycle(record: RunRecord, index: int, plant: Plant | None, tol: float,
                 output_map: OutputMap | None) -> CycleAudit | None:
    cycle = record.cycles[index]
    cert = cycle.certificate
    if cert is None:
        return None
    row = CycleAudit(index=index, t=cycle.t, certified=cycle.status == "optimal",
                     errors_in_set=cycle.errors_in_set,
                     model_error_bounded=cert.model_error_bounded)
    idx, truth = _flown_truth(record, cert, cycle.t, plant, output_map)
    if idx.size:
        dist = _distances(cert, idx, truth)
        over = dist - cert.model_radius[idx]
        row.flown_points = int(idx.size)
        row.flown_inside = bool(np.all(over <= tol))
        row.flown_excursion, row.flown_distance = float(over.max()), float(dist.max())
        rho = cert.model_radius[idx]
        if np.any(rho > 0):
            row.flown_ratio = float(np.max(dist[rho > 0] / rho[rho > 0]))
    other = np.flatnonzero(~cert.flown)
    if plant is not None and other.size:
        start = int(np.searchsorted(record.times, cycle.t - 1e-9))
        rows: list[FloatArray] = []
        for spec in np.unique(cert.spec[other]):
            pts = other[cert.spec[other] == spec]
            states = _integrate(plant, record.states[start], cert.u, cert.offsets[spec],
                                cert.durations[spec], cert.times[pts])
            rows.append(_distances(cert, pts, _positions(record, states, output_map))
                        - cert.model_radius[pts])
        over = np.concatenate(rows)
        row.other_points = int(over.size)
        row.other_inside = bool(np.all(over <= tol))
        row.other_excursion = float(over.max())
        row.other_distance = float((over + cert.model_radius[other]).max())
    return row


def audit_run(record: RunRecord, plant: Plant | None = None,
              tol: float = AUDIT_TOLERANCE, output_map: OutputMap | None = None) -> RunAudit:
    """Audit every cycle of ``record`` against the truth.

    Parameters
    ----------
    record : RunRecord
        A run of :func:`~robust_myopic.sim.simulate.run_closed_loop` (its cycles carry their
        certified sets).
    plant : Plant, optional
        The true plant: needed for the counterfactual check points (look-ahead point,
        tube, continuation) and for flown points between recorded samples.
    tol : float, optional
        Distance beyond ``ρ_k`` still counted inside (:data:`AUDIT_TOLERANCE`).
    output_map : OutputMap, optional
        The controller's output map, for a run that had one (the record's ``outputs``): the
        truth's positions between recorded samples are ``h`` of the integrated states.

    Returns
    -------
    RunAudit

    Raises
    ------
    InvalidParameterError
        A run with outputs audited with a plant but without its ``output_map``.
    """
    if record.outputs is not None and output_map is None and plant is not None:
        raise InvalidParameterError(
            "this run steered an output map (record.outputs is set): pass "
            "output_map=controller.output_map so the integrated truth is mapped like the run")
    rows = [_audit_cycle(record, i, plant, tol, output_map) for i in range(len(record.cycles))]
    return RunAudit([r for r in rows if r is not None])
