"""Campaigns: executor-independent results, kill -9 and resume, faults that never crash."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from robust_myopic.studies.campaign import draw, run_campaign
from robust_myopic.studies.executors import make_executor

OUTCOME = ("controller", "formulation", "error_model", "error", "delta", "collided",
           "min_clearance", "final_distance", "cycles", "fallback_cycles", "status")


def outcomes(results):
    return [[tuple(row.get(k) for k in OUTCOME) for row in r["results"]] for r in results]


def test_draws_are_seeded_per_run():
    a = draw("example1", 7, 3)
    assert a == draw("example1", 7, 3)
    assert a != draw("example1", 8, 3) and a != draw("example1", 7, 4)
    models = {draw("asteroid", i, 0).error_model for i in range(4)}
    assert models == {"constant", "uniform", "random-walk", "adversarial"}
    assert all(draw("example1", i, 0).delta >= draw("example1", i, 0).error for i in range(20))


@pytest.mark.extras
def test_serial_process_and_dask_executors_give_identical_results(tmp_path):
    pytest.importorskip("dask.distributed", reason="needs the optional [dask] extra")
    got = {}
    for kind in ("serial", "process", "dask"):
        with make_executor(kind, workers=2) as pool:
            got[kind] = run_campaign("example1", 3, seed=5, formulations=("box-socp",),
                                     executor=pool, out=tmp_path / kind, cycles=10)
    assert outcomes(got["serial"]) == outcomes(got["process"]) == outcomes(got["dask"])
    assert [r["spec"] for r in got["serial"]] == [r["spec"] for r in got["dask"]]


def test_a_killed_campaign_resumes_to_exactly_n_results(tmp_path):
    out = tmp_path / "camp"
    cmd = [sys.executable, "-m", "robust_myopic.cli", "campaign", "--scenario", "example1",
           "--runs", "6", "--executor", "serial", "--cycles", "12", "--out", str(out)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    runs = out / "runs"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(runs.glob("*.json"))) < 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = sorted(runs.glob("*.json"))
    assert 2 <= len(finished) < 6, "kill the campaign mid-way"
    for path in finished:  # every visible result file is complete
        json.loads(path.read_text())
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    names = sorted(p.name for p in runs.glob("*.json"))
    assert names == [f"example1-{i:06d}.json" for i in range(6)]
    assert not list(runs.glob(".*"))  # no partial files left
    report = json.loads((out / "campaign.json").read_text())
    assert len(report["runs"]) == 6 and len({r["index"] for r in report["runs"]}) == 6
    # throughput counts what this invocation ran (the resumed runs are not re-counted)
    tp = report["throughput"]
    assert tp["workers"] == 1 and tp["runs_executed"] == 6 - len(finished)
    assert tp["runs_per_minute"] == pytest.approx(
        tp["runs_executed"] / (tp["invocation_wall_s"] / 60.0))
    assert tp["runs_per_minute_per_core"] == pytest.approx(tp["runs_per_minute"])
    walls = sorted(json.loads(p.read_text())["wall_time_s"] for p in runs.glob("*.json"))
    assert tp["run_wall_median_s"] == pytest.approx(float(np.median(walls)))


def test_injected_faults_become_recorded_fallbacks(tmp_path, monkeypatch):
    from dataclasses import replace

    from robust_myopic.sim.observation import ObservationModel
    from robust_myopic.sim.plant import DoubleIntegrator
    from robust_myopic.sim.simulate import run_closed_loop
    from robust_myopic.solvers import registry
    from robust_myopic.solvers.exact.sampling import SamplingSolver
    from robust_myopic.studies.scenarios import Example1Config, example1_controller

    class Flaky(SamplingSolver):
        name = "flaky-test"

        def __init__(self):
            super().__init__({"grid_budget": 100, "refine_levels": 1, "polish": False})
            self.calls = 0

        def solve(self, problem):
            self.calls += 1
            if self.calls % 3 == 0:
                from robust_myopic import SolverError

                raise SolverError("injected solver failure")
            return super().solve(problem)

    # registered for this test only (monkeypatch removes it afterwards)
    monkeypatch.setitem(registry._REGISTRY, "flaky-test", lambda options, solver: Flaky())

    class NanSensor(ObservationModel):
        name = "nan-sensor"

        def __init__(self):
            super().__init__(np.zeros(4))
            self.k = 0

        def _error(self, t, x):
            self.k += 1
            return np.full(4, np.nan) if self.k == 5 else np.zeros(4)

    cfg = replace(Example1Config(), cycles=8)
    rec = run_closed_loop(
        DoubleIntegrator(2), example1_controller(cfg, formulation="flaky-test"), cfg.x0,
        cfg.cycles, position_index=[0, 1], target=cfg.target, obstacle=cfg.obstacle(),
        observation=NanSensor(),
    )
    statuses = [c.status for c in rec.cycles]
    assert "solver_error" in statuses and "observation_nan" in statuses
    assert rec.summary()["fallback_cycles"] >= 2 and rec.status == "completed"
    # a solver time limit: Clarabel stops, the decision falls back and says so
    limited = replace(cfg, formulation_options={"solver_options": {"time_limit": 1e-9}})
    ctrl = example1_controller(limited, formulation="box-socp")
    rec = run_closed_loop(DoubleIntegrator(2), ctrl, cfg.x0, 3, position_index=[0, 1],
                          target=cfg.target, obstacle=cfg.obstacle())
    assert all(c.fallback is not None for c in rec.cycles)
    assert {c.status for c in rec.cycles} <= {"solver_error", "infeasible"}

    class Exploding(DoubleIntegrator):
        def propagate(self, x0, u, duration, steps):
            from robust_myopic import NonFiniteError

            raise NonFiniteError("injected NaN from the simulator")

    rec = run_closed_loop(Exploding(2), example1_controller(cfg, formulation="box-socp"),
                          cfg.x0, 3, position_index=[0, 1], target=cfg.target)
    assert rec.status == "simulator_nan"


@pytest.mark.slow
def test_campaign_size_example1_robust_never_collides(tmp_path):
    from robust_myopic.jobs import campaign_job

    report = campaign_job(tmp_path, scenario="example1", runs=1000, formulations=("box-socp",),
                          executor="process", cycles=24, echo=False)
    robust = [g for g in report["groups"] if g["controller"] == "robust"]
    assert sum(g["collisions"] for g in robust) == 0
    assert sum(g["collisions"] for g in report["groups"] if g["controller"] == "nominal") > 0


def test_campaign_cli_bad_input(tmp_path, capsys):
    from robust_myopic.cli import main

    assert main(["campaign", "--scenario", "example1", "--runs", "0", "--out",
                 str(tmp_path)]) == 2
    assert "runs" in capsys.readouterr().err
    assert main(["campaign", "--scenario", "example1", "--runs", "2", "--formulation",
                 "magic", "--out", str(tmp_path)]) == 2
    assert "formulation" in capsys.readouterr().err
    # bad input is refused before any work: no run started, nothing written
    assert not (tmp_path / "runs").exists() and not (tmp_path / "campaign.json").exists()


def _children(pid: int) -> set[int]:
    """Child processes of ``pid`` (Linux /proc)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            continue
    return out


def _alive(pid: int) -> bool:
    """Running (not gone, not a zombie waiting for a reaper)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


#: Runs of the interrupted campaigns (minutes of work: never done before the signal).
BUSY_RUNS = 400


def _busy_campaign(out: Path) -> tuple[subprocess.Popen, set[int]]:
    """A 2-worker process-pool campaign, returned once its workers are computing runs."""
    # far more runs than finish before the signal: the campaign must still be running then
    cmd = [sys.executable, "-m", "robust_myopic.cli", "campaign", "--scenario", "example1",
           "--runs", str(BUSY_RUNS), "--cycles", "10", "--workers", "2", "--out", str(out)]
    # SIGINT at its default in the campaign even when this test runs where it is ignored (a
    # background job of a non-interactive shell inherits SIG_IGN, and Python then installs no
    # KeyboardInterrupt handler): the test is about a terminal's Ctrl-C
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, text=True, preexec_fn=_default_sigint)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "runs").glob("*.json")):
        time.sleep(0.1)
    assert list((out / "runs").glob("*.json")), "the campaign never finished a run"
    workers = {c for c in _children(proc.pid) if _alive(c)}
    assert len(workers) >= 2  # two pool workers (and the spawn resource tracker)
    return proc, workers


needs_proc = pytest.mark.skipif(not Path("/proc/self/task").exists(),
                                reason="lists child processes through Linux /proc")


@needs_proc
def test_workers_end_when_the_campaign_is_killed(tmp_path):
    proc, workers = _busy_campaign(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 5.0
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)], "orphaned workers are still running"


#: Seconds an interrupted campaign may take to end: only a hang guard, generous for a loaded
#: machine (it ends in about a second; the outcome, not the time, is what is checked).
CTRL_C_TIMEOUT_S = 300


@needs_proc
def test_ctrl_c_ends_the_pool_and_keeps_the_finished_runs(tmp_path):
    proc, workers = _busy_campaign(tmp_path)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    try:
        _, err = proc.communicate(timeout=CTRL_C_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # leave no campaign behind
        proc.communicate()
        pytest.fail(f"the campaign did not end within {CTRL_C_TIMEOUT_S} s of Ctrl-C")
    # interrupted, not completed: the exit status and message of a Ctrl-C
    assert proc.returncode == 130
    assert "interrupted" in err and "resume" in err and "Traceback" not in err
    kept = sorted((tmp_path / "runs").glob("*.json"))
    assert 1 <= len(kept) < BUSY_RUNS and f"{len(kept)} finished runs" in err
    for path in kept:  # every kept result is complete
        assert json.loads(path.read_text())["results"]
    # nothing partial: the folder holds the complete results only (no temporary file)
    assert sorted((tmp_path / "runs").iterdir()) == kept
    names = {f"example1-{i:06d}.json" for i in range(BUSY_RUNS)}
    assert {p.name for p in kept} <= names  # runs may finish out of order across workers
    # the pool's workers were ended with the campaign (polled: gone as soon as they are)
    deadline = time.time() + 60.0
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)]


def test_process_workers_get_their_share_of_blas_threads(monkeypatch):
    """Each of n workers reads cpu_count // n BLAS threads at start-up (never oversubscribed);
    a value the user set is kept, and the campaign process's environment is restored."""
    from robust_myopic.studies.executors import BLAS_THREAD_VARIABLES, thread_share

    for key in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "7")
    with make_executor("process", 2) as pool:
        seen = {k: pool.submit(os.getenv, k).result() for k in BLAS_THREAD_VARIABLES}
    assert seen["OPENBLAS_NUM_THREADS"] == seen["OMP_NUM_THREADS"] == str(thread_share(2))
    assert thread_share(2) == max(1, (os.cpu_count() or 1) // 2)
    assert seen["MKL_NUM_THREADS"] == "7"
    assert "OPENBLAS_NUM_THREADS" not in os.environ and os.environ["MKL_NUM_THREADS"] == "7"


def test_a_resumed_campaign_says_which_commits_wrote_its_runs(tmp_path, monkeypatch):
    """Each run file names the checkout that ran it; resuming counts them on the page."""
    import robust_myopic.jobs.campaign as job
    from robust_myopic.jobs.campaign import campaign_job

    monkeypatch.setattr(job, "git_commit", lambda: {"commit": "a1b2c3d4e5f6a7b8", "dirty": False})
    args = {"scenario": "example1", "runs": 2, "cycles": 2, "executor": "serial",
            "controllers": ("robust",), "echo": False}
    campaign_job(tmp_path, **args)
    files = sorted((tmp_path / "runs").glob("example1-*.json"))
    assert [json.loads(f.read_text())["written_by"] for f in files] == [
        {"commit": "a1b2c3d4e5f6a7b8", "dirty": False}] * 2
    assert "| note |" not in (tmp_path / "campaign.md").read_text()  # nothing was resumed
    data = json.loads(files[0].read_text())
    del data["written_by"]  # a run file from before the field existed
    files[0].write_text(json.dumps(data))
    campaign_job(tmp_path, **{**args, "runs": 3})
    page = (tmp_path / "campaign.md").read_text()
    assert ("| note | 2 of 3 runs were read from the run files already in the folder (written "
            "by earlier invocations); the run files' commits: 2 by a1b2c3d4e5f6, 1 by not "
            "recorded |") in page
    # the table's distance quantiles are the groups' own (campaign.json)
    group = json.loads((tmp_path / "campaign.json").read_text())["groups"][0]
    header, _, row = [line for line in page.splitlines() if line.startswith("| scenario")
                      or line.startswith("|-") or line.startswith("| example1")][:3]
    cells = dict(zip([c.strip() for c in header.split("|")[1:-1]],
                     [c.strip() for c in row.split("|")[1:-1]], strict=True))
    assert float(cells["final_distance_p90_m"]) == pytest.approx(
        group["final_distance"]["p90"], abs=5e-4)
    assert cells["landing_error_p90_m"] == "-"  # Example 1 is not a landing
