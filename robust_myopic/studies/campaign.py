"""Monte Carlo safety campaigns: seeded draws, any executor, loss-free and resumable.

Each campaign run ``i`` draws a scenario from ``numpy.random.SeedSequence((seed,
scenario_id, i))`` — start, obstacle placement, error model (the four models in
turn), error bound ``e`` and the robust bound ``Δ = ratio·e`` with ``ratio >= 1``
— and simulates, for every selected formulation, the nominal and the robust
controller on it. Runs are submitted to any :class:`concurrent.futures.Executor`
(serial, a process pool, or Dask's ``Client.get_executor()``); because every
run carries its own seed, the results do not depend on the executor. Each
finished run is written atomically to ``DIR/runs/<scenario>-<index>.json``; a
restarted campaign skips the runs already on disk.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_json
from ..errors import InvalidParameterError, RobustMyopicError
from ..sim.observation import ERROR_MODELS
from ..sim.simulate import CycleEvent

__all__ = [
    "SCENARIOS",
    "RunSpec",
    "SerialExecutor",
    "aggregate",
    "draw",
    "execute",
    "make_executor",
    "run_campaign",
]

SCENARIOS = ("example1", "asteroid")
_ERROR_MODELS = ("constant", "uniform", "random-walk", "adversarial")
assert set(_ERROR_MODELS) == set(ERROR_MODELS)


@dataclass(frozen=True)
class RunSpec:
    """One campaign draw."""

    scenario: str
    index: int
    seed: int
    error_model: str
    error: float
    ratio: float
    start_offset: tuple[float, ...]
    obstacle_offset: tuple[float, ...]
    obstacle_radius: float

    @property
    def delta(self) -> float:
        """The robust bound ``Δ = ratio · e`` (>= e)."""
        return self.ratio * self.error

    @property
    def run_id(self) -> str:
        """File stem of the run."""
        return f"{self.scenario}-{self.index:06d}"


def draw(scenario: str, index: int, campaign_seed: int) -> RunSpec:
    """The seeded scenario of campaign run ``index`` (independent of every other run)."""
    if scenario not in SCENARIOS:
        raise InvalidParameterError(
            f"unknown scenario {scenario!r}; valid scenarios are {list(SCENARIOS)}"
        )
    sid = SCENARIOS.index(scenario)
    rng = np.random.default_rng(np.random.SeedSequence((int(campaign_seed), sid, int(index))))
    model = _ERROR_MODELS[index % len(_ERROR_MODELS)]
    start: tuple[float, ...]
    obstacle: tuple[float, ...]
    if scenario == "example1":
        error = float(rng.uniform(0.5, 2.5))
        ratio = float(rng.uniform(1.0, 1.5))
        start = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)))
        obstacle = (float(rng.uniform(-5, 5)),)
        radius = float(rng.uniform(13.0, 17.0))
    else:
        error = float(rng.uniform(1.0, 4.0))
        ratio = float(rng.uniform(1.0, 2.0))
        start = tuple(float(v) for v in rng.uniform(-10, 10, 3))
        obstacle = tuple(float(v) for v in rng.uniform(-3, 3, 2))
        radius = float(rng.uniform(13.0, 17.0))
    return RunSpec(scenario, int(index), int(rng.integers(2**31 - 1)), model, error, ratio,
                   start, obstacle, radius)


def execute(
    scenario: str, index: int, campaign_seed: int, formulations: Sequence[str],
    cycles: int | None = None, sampling_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Simulate one draw for every formulation, nominal and robust (top-level: picklable).

    ``sampling_options`` configure the exact sampling solver (e.g. a coarser grid
    for large campaigns: its hard-constraint test is exact at any grid size).
    """
    spec = draw(scenario, index, campaign_seed)
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    for formulation in formulations:
        for controller in ("nominal", "robust"):
            delta = spec.delta if controller == "robust" else None
            options = sampling_options if formulation == "sampling" else None
            try:
                record = _simulate(spec, controller, delta, formulation, cycles, options)
                row = record.summary()
            except RobustMyopicError as exc:
                row = {"scenario": scenario, "controller": controller, "formulation": formulation,
                       "error_model": spec.error_model, "error": spec.error, "delta": delta,
                       "status": f"error: {exc}", "collided": None}
            rows.append(row)
    return {"spec": {**asdict(spec), "delta": spec.delta}, "results": rows,
            "wall_time_s": time.perf_counter() - start}


def _simulate(spec: RunSpec, controller: str, delta: float | None, formulation: str,
              cycles: int | None, options: dict[str, Any] | None) -> Any:
    if spec.scenario == "example1":
        from .scenarios.example1 import Example1Config, run_example1

        base = Example1Config()
        cfg = replace(
            base,
            x0=(base.x0[0] + spec.start_offset[0], base.x0[1] + spec.start_offset[1], 0.0, 0.0),
            obstacle_center=(base.obstacle_center[0] + spec.obstacle_offset[0], 0.0),
            obstacle_radius=spec.obstacle_radius,
            cycles=cycles or base.cycles,
            solver_options=dict(options or {}),
        )
        return run_example1(cfg, controller=controller, error=spec.error, delta=delta,
                            error_model=spec.error_model, formulation=formulation,
                            seed=spec.seed)
    from .scenarios.asteroid import (
        PAPER_OBSTACLE,
        PAPER_R0,
        AsteroidConfig,
        build_scene,
        run_asteroid,
    )

    probe = build_scene(AsteroidConfig())
    shift = probe.target - np.asarray((-26.0, 0.0, 243.0))
    center = np.asarray(PAPER_OBSTACLE) + shift
    center[:2] += spec.obstacle_offset
    base_a = AsteroidConfig()
    r0 = np.asarray(PAPER_R0) + shift + np.asarray(spec.start_offset)
    cfg_a = replace(
        base_a,
        r0=(float(r0[0]), float(r0[1]), float(r0[2])),
        obstacle_center=(float(center[0]), float(center[1]), float(center[2])),
        obstacle_radius=spec.obstacle_radius,
        cycles=cycles or base_a.cycles,
        solver_options=dict(options or {}),
    )
    return run_asteroid(cfg_a, controller=controller, error=spec.error, delta=delta,
                        error_model=spec.error_model, formulation=formulation, seed=spec.seed)


class SerialExecutor(Executor):
    """An executor that runs each task at submission (for debugging and small campaigns)."""

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered through the future, as other executors do
            future.set_exception(exc)
        return future


#: How often (s) a process-pool worker checks that the campaign that started it is alive.
PARENT_CHECK_INTERVAL = 0.5


def _watch_parent(parent_pid: int, interval: float) -> None:
    """End this worker as soon as its parent is gone (it is then re-parented)."""
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(interval)


def _worker_init(parent_pid: int, interval: float) -> None:
    """Process-pool worker start-up: Ctrl-C is the parent's, and the worker dies with it.

    A worker ignores SIGINT (the campaign process handles Ctrl-C and ends the
    pool itself) and runs a daemon thread that exits the worker when its parent
    process has died, e.g. after ``kill -9``: no orphan keeps computing runs
    that nobody will write.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent_pid, interval), daemon=True,
                     name="robust-myopic-parent-watch").start()


def _end_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel queued runs and end the running workers now (runs already written are kept)."""
    pool.shutdown(wait=False, cancel_futures=True)
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)
        if process.is_alive():  # pragma: no cover - SIGTERM ignored
            process.kill()


@contextmanager
def make_executor(kind: str, workers: int | None = None,
                  scheduler: str | None = None) -> Iterator[Executor]:
    """``serial``, ``process`` (a local process pool) or ``dask`` (``Client.get_executor()``).

    ``scheduler`` is a Dask scheduler address; without it a ``LocalCluster`` of
    ``workers`` single-threaded worker processes is started and stopped.

    Process-pool workers end when the campaign process dies (checked every
    :data:`PARENT_CHECK_INTERVAL` seconds) and ignore Ctrl-C; if the body raises
    (``KeyboardInterrupt`` included), queued runs are cancelled and running
    workers terminated at once instead of being waited for.
    """
    n = workers or os.cpu_count() or 1
    if kind == "serial":
        yield SerialExecutor()
    elif kind == "process":
        import multiprocessing

        pool = ProcessPoolExecutor(max_workers=n,
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_init,
                                   initargs=(os.getpid(), PARENT_CHECK_INTERVAL))
        try:
            yield pool
        except BaseException:
            _end_pool(pool)
            raise
        pool.shutdown(wait=True)
    elif kind == "dask":
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:
            raise InvalidParameterError(
                "executor 'dask' needs the optional extra: pip install -e '.[dask]'"
            ) from exc
        if scheduler:
            try:
                client = Client(scheduler, timeout=5)
            except (OSError, TimeoutError) as exc:
                raise InvalidParameterError(
                    f"cannot reach the Dask scheduler {scheduler!r} ({exc}); check the address "
                    "or drop --scheduler to start a LocalCluster"
                ) from exc
            cluster = None
        else:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        try:
            yield client.get_executor()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        raise InvalidParameterError(
            f"unknown executor {kind!r}; valid executors are ['dask', 'process', 'serial']"
        )


def _finished(folder: Path, scenario: str) -> set[int]:
    """Indices of the runs already on disk; stale temporary files are removed."""
    folder.mkdir(parents=True, exist_ok=True)
    for tmp in folder.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
    done = set()
    for path in folder.glob(f"{scenario}-*.json"):
        try:
            done.add(int(path.stem.split("-")[-1]))
        except ValueError:
            continue
    return done


def run_campaign(
    scenario: str, runs: int, *, seed: int = 0, formulations: Sequence[str] = ("box-socp",),
    executor: Executor, out: Path, cycles: int | None = None, progress: Any = None,
    sampling_options: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Run (or resume) a campaign; returns the ``runs`` results in index order."""
    folder = Path(out) / "runs"
    done = _finished(folder, scenario)
    todo = [i for i in range(runs) if i not in done]
    if progress is not None:
        progress(len(done & set(range(runs))))
    # a bounded window of tasks in flight: each finished run is written before more are queued
    # (a serial executor runs one at a time; a pool stays busy with 2 tasks per worker)
    window = 1 if isinstance(executor, SerialExecutor) else 2 * (os.cpu_count() or 1)
    pending: dict[Future[Any], int] = {}
    queue = iter(todo)
    while True:
        for index in queue:
            pending[executor.submit(execute, scenario, index, seed, tuple(formulations),
                                    cycles, sampling_options)] = index
            if len(pending) >= window:
                break
        if not pending:
            break
        finished, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in finished:
            index = pending.pop(future)
            atomic_write_json(folder / f"{scenario}-{index:06d}.json", future.result())
            if progress is not None:
                progress(1)
    import json

    return [json.loads((folder / f"{scenario}-{i:06d}.json").read_text()) for i in range(runs)]


def _quantiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p90": None, "max": None}
    arr = np.asarray(values, dtype=float)
    return {"p50": float(np.median(arr)), "p90": float(np.percentile(arr, 90)),
            "max": float(arr.max())}


def aggregate(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows per scenario × error model × controller × formulation (fields in the README)."""
    groups: dict[tuple[str, str, str, str], list[dict[str, Any]]] = {}
    for result in results:
        for row in result["results"]:
            key = (row["scenario"], row["error_model"], row["controller"], row["formulation"])
            groups.setdefault(key, []).append(row)
    out = []
    for (scenario, model, controller, formulation), rows in sorted(groups.items()):
        ok = [r for r in rows if r.get("collided") is not None]
        collisions = sum(bool(r["collided"]) for r in ok)
        landed = [r["landing_error"] for r in ok if r.get("landing_error") is not None]
        out.append({
            "scenario": scenario, "error_model": model, "controller": controller,
            "formulation": formulation, "runs": len(rows), "collisions": collisions,
            "collision_rate": collisions / len(ok) if ok else None,
            "errored_runs": len(rows) - len(ok),
            "runs_without_guarantee": sum(r.get("delta_covers_error") is False for r in rows),
            "final_distance": _quantiles([r["final_distance"] for r in ok]),
            "landing_error": _quantiles(landed),
            "landed_runs": len(landed),
            "fallback_cycles": int(sum(r.get("fallback_cycles", 0) for r in ok)),
            "infeasible_cycles": int(sum(r.get("infeasible_cycles", 0) for r in ok)),
            "wall_time_s": float(sum(r.get("wall_time_s", 0.0) for r in ok)),
            "statuses": {s: sum(r.get("status") == s for r in rows)
                         for s in sorted({str(r.get("status")) for r in rows})},
        })
    return out


def true_model(plant: Any, x: np.ndarray, probe_inputs: np.ndarray, eps: float) -> Any:
    """A :class:`~robust_myopic.learning.LearnedModel` whose derivative is the truth at ``x``.

    Its difference quotients are the true derivatives ``f(x) + g(x) w_j`` at the
    probe inputs, so ``v(u) = f(x) + g(x) u`` exactly and its latest state is ``x``.
    """
    from ..learning import LearnedModel, affine_weights

    W = np.asarray(probe_inputs, dtype=float)
    m = W.shape[1]
    lambda0, Lambda = affine_weights(W)
    quotients = np.stack([plant.derivative(x, w) for w in W], axis=1)
    return LearnedModel(observations=np.tile(x, (m + 2, 1)), probe_inputs=W, eps=float(eps),
                        lambda0=lambda0, Lambda=Lambda, quotients=quotients,
                        v0=quotients @ lambda0, V=quotients @ Lambda)


def theorem1_check(runs: int = 2, seed: int = 0, cycles: int = 40,
                   formulation: str = "sampling") -> dict[str, Any]:
    """Real suboptimality of robust decisions under the true dynamics, beside Theorem 1.

    For Example 1 draws (robust controller, Δ = ratio·e), at every decision the
    goodness is rebuilt with the *true* derivative at the *true* state;
    ``subopt = max_u G_true(u) - G_true(u+)`` (exact sampling solver). The
    bound uses M1 = 1 (exact for the double integrator), M0 = max(1, largest
    speed), δ the probe size, ε, Δ, and L estimated as the largest gradient norm
    of G_true with respect to the latest state and the derivative at ``u+``
    (central differences). Cycles with ``G = -inf`` are counted, not measured.
    """
    from ..learning import LearnedModel
    from ..problem import build_problem
    from ..sim.plant.systems import DoubleIntegrator
    from ..solvers.sampling import SamplingSolver
    from .scenarios.example1 import Example1Config, run_example1
    from .theory import theorem1_bound

    exact = SamplingSolver()
    plant = DoubleIntegrator(2)
    subopt: list[float] = []
    grads: list[float] = []
    speeds: list[float] = []
    skipped = 0
    spec_rows = []
    for index in range(runs):
        spec = draw("example1", index, seed)
        base = Example1Config()
        cfg = replace(
            base, cycles=cycles,
            x0=(base.x0[0] + spec.start_offset[0], base.x0[1] + spec.start_offset[1], 0.0, 0.0),
            obstacle_center=(base.obstacle_center[0] + spec.obstacle_offset[0], 0.0),
            obstacle_radius=spec.obstacle_radius,
        )

        def measure(event: CycleEvent) -> None:
            nonlocal skipped
            controller, decision, x = event.controller, event.decision, event.truth
            inputs = controller.probes.inputs(decision.u)
            model = true_model(plant, x, inputs, controller.eps)

            def goodness(m: LearnedModel, u: np.ndarray) -> float:
                problem = build_problem(m, controller.predictor, controller.goodness,
                                        controller.probes, controller.input_set, None,
                                        reference_u=u)
                return float(exact.evaluate(problem, u)[0])

            problem = build_problem(model, controller.predictor, controller.goodness,
                                    controller.probes, controller.input_set, None,
                                    reference_u=decision.u)
            best = exact.solve(problem).value
            mine = float(exact.evaluate(problem, decision.u)[0])
            speeds.append(float(np.linalg.norm(x[2:])))
            if not (np.isfinite(best) and np.isfinite(mine)):
                skipped += 1
                return
            subopt.append(max(best - mine, 0.0))
            h = 1e-4
            grad = []
            for k in range(x.size):
                dx = np.zeros_like(x)
                dx[k] = h
                up = goodness(true_model(plant, x + dx, inputs, controller.eps), decision.u)
                dn = goodness(true_model(plant, x - dx, inputs, controller.eps), decision.u)
                grad.append((up - dn) / (2 * h))
            for k in range(x.size):
                dv = np.zeros(x.size)
                dv[k] = h
                shifted = [replace(model, v0=model.v0 + s * dv,
                                   quotients=model.quotients + s * dv[:, None]) for s in (1, -1)]
                grad.append((goodness(shifted[0], decision.u)
                             - goodness(shifted[1], decision.u)) / (2 * h))
            if np.all(np.isfinite(grad)):
                grads.append(float(np.linalg.norm(grad)))

        run_example1(cfg, controller="robust", error=spec.error, delta=spec.delta,
                     error_model=spec.error_model, formulation=formulation, seed=spec.seed,
                     on_cycle=measure)
        spec_rows.append({**asdict(spec), "delta": spec.delta})
    cfg0 = Example1Config()
    L = max(grads) if grads else float("nan")
    M0 = max(1.0, max(speeds) if speeds else 1.0)
    deltas = [row["delta"] for row in spec_rows]
    bound = theorem1_bound(L=L, M0=M0, M1=1.0, m=2, delta=cfg0.probe_size, eps=cfg0.eps,
                           Delta=max(deltas)) if np.isfinite(L) else None
    return {
        "runs": spec_rows, "cycles_measured": len(subopt), "cycles_skipped_infinite": skipped,
        "suboptimality": _quantiles(subopt), "constants": {"L": L, "M0": M0, "M1": 1.0,
                                                          "delta": cfg0.probe_size,
                                                          "eps": cfg0.eps,
                                                          "Delta": max(deltas)},
        "bound": bound,
        "bound_over_max_suboptimality": (bound / max(subopt) if bound and subopt and max(subopt)
                                         else None),
        "formulation": formulation,
    }
