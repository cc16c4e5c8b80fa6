"""``robust-myopic compare``: robust-myopic against do-mpc's robust multi-stage NMPC.

Without do-mpc: every bad argument is named before anything runs, the missing extra is said
with its install command, and the robust-myopic side is the scenes' own runs. With do-mpc
(marked ``extras``): the NMPC's model is the plant, it reaches the goal with perfect
observations, both controllers meet the same errors, a failed IPOPT solve holds the input and
is counted, and the files carry the documented fields.
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from robust_myopic.cli import main
from robust_myopic.errors import (
    InvalidParameterError,
    MissingExtraError,
    NonFiniteError,
    RobustMyopicError,
    UnknownFormulationError,
)
from robust_myopic.jobs import compare_job
from robust_myopic.sim.record import load_run
from robust_myopic.studies.compare import check_compare, compare_row, compare_runs
from robust_myopic.studies.compare_scenes import compare_scene
from robust_myopic.studies.nmpc import import_do_mpc
from robust_myopic.studies.scenarios.example1 import Example1Config, run_example1
from robust_myopic.studies.scenarios.unicycle import UnicycleConfig, run_unicycle

OUTPUTS = Path(__file__).resolve().parents[2] / "docs" / "outputs.md"


def needs_do_mpc():
    pytest.importorskip("do_mpc", reason="needs do-mpc, the optional [compare] extra")


@pytest.fixture
def no_do_mpc(monkeypatch):
    """do-mpc and CasADi absent (an import of either raises ImportError)."""
    monkeypatch.setitem(sys.modules, "do_mpc", None)
    monkeypatch.setitem(sys.modules, "casadi", None)


BAD = [
    ({"scenes": ("example1", "mars")}, InvalidParameterError, "scenes"),
    ({"scenes": ()}, InvalidParameterError, "scenes"),
    ({"scenes": ("unicycle", "unicycle")}, InvalidParameterError, "scenes"),
    ({"errors": {"example1": (0.5, -1.0)}}, InvalidParameterError, "errors of example1"),
    ({"errors": {"unicycle": (float("nan"),)}}, NonFiniteError, "errors of unicycle"),
    ({"errors": {"unicycle": ()}}, InvalidParameterError, "errors of unicycle"),
    ({"errors": {"example1": "0.5"}}, InvalidParameterError, "errors of example1"),
    ({"scenes": ("unicycle",), "errors": {"example1": (0.5,)}}, InvalidParameterError,
     "errors were given for"),
    ({"error_models": ("gaussian",)}, InvalidParameterError, "error model"),
    ({"error_models": ("uniform", "uniform")}, InvalidParameterError, "error_models"),
    ({"error_models": ()}, InvalidParameterError, "error_models"),
    ({"seed": -1}, InvalidParameterError, "seed"),
    ({"seeds": 0}, InvalidParameterError, "seeds"),
    ({"seeds": 1.5}, InvalidParameterError, "seeds"),
    ({"cycles": 0}, InvalidParameterError, "cycles"),
    ({"cycles": 2.5}, InvalidParameterError, "cycles"),
    ({"cycles": {"mars": 3}}, InvalidParameterError, "cycles were given for"),
    ({"controllers": ("robust-myopic", "lqr")}, InvalidParameterError, "controllers"),
    ({"controllers": ()}, InvalidParameterError, "controllers"),
    ({"formulation": "lp"}, UnknownFormulationError, "formulation"),
]


@pytest.mark.parametrize("kwargs, error, pattern", BAD, ids=[str(b[0]) for b in BAD])
def test_bad_arguments_are_named_before_anything_runs(kwargs, error, pattern, tmp_path,
                                                      no_do_mpc):
    with pytest.raises(error, match=pattern) as exc:
        check_compare(**kwargs)
    assert isinstance(exc.value, RobustMyopicError) and isinstance(exc.value, ValueError)
    with pytest.raises(error, match=pattern):  # the job checks first: no extra needed, no file
        compare_job(tmp_path / "out", echo=False, **kwargs)
    assert not (tmp_path / "out").exists()


def test_a_scene_and_the_nmpc_view_of_it_check_their_arguments(no_do_mpc):
    with pytest.raises(InvalidParameterError, match="unknown scene 'mars'"):
        compare_scene("mars")
    nmpc = compare_scene("unicycle").nmpc
    with pytest.raises(InvalidParameterError, match="offset_index must be position"):
        replace(nmpc, offset_index=(2,))
    with pytest.raises(InvalidParameterError, match="terminal_weights needs one weight"):
        replace(nmpc, terminal_weights=(0.0,))
    assert nmpc.scenarios(0.6).shape == (9, 2) and nmpc.scenarios(0.0).tolist() == [[0.0, 0.0]]
    assert nmpc.scenarios(0.6)[0].tolist() == [0.0, 0.0]  # the nominal first


def test_the_defaults_fill_in_per_scene():
    args = check_compare(scenes=("unicycle", "example1"), errors={"example1": (0.0, 2)},
                         seed=4, seeds=2, cycles={"unicycle": 7})
    assert args["scenes"] == ("unicycle", "example1")
    assert args["errors"] == {"unicycle": (0.3, 0.6, 1.0), "example1": (0.0, 2.0)}
    assert args["seeds"] == (4, 5) and args["cycles"] == {"unicycle": 7, "example1": None}


def test_without_do_mpc_the_missing_extra_is_said_with_its_command(tmp_path, capsys,
                                                                   no_do_mpc):
    with pytest.raises(MissingExtraError, match=r"\[compare\]") as exc:
        import_do_mpc()
    assert isinstance(exc.value, ImportError) and "pip install" in str(exc.value)
    with pytest.raises(MissingExtraError):
        compare_runs(errors={"example1": (0.5,), "unicycle": (0.6,)}, cycles=2)
    assert main(["compare", "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "[compare]" in err and "pip install" in err and "do-mpc" in err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "compare.json").exists()


def _first_within(record, radius, cycle):
    """Independent arrival: the first recorded true position within ``radius``, in cycles."""
    for t, p in zip(record.times, record.positions, strict=True):
        if np.hypot(*(p - record.target)) <= radius:
            return t / cycle
    return None


def test_the_robust_myopic_rows_are_the_scenes_own_runs(no_do_mpc):
    """Without do-mpc the robust-myopic side runs, and each run is what run_example1 /
    run_unicycle give for the same arguments (Δ = e), its row read from that record."""
    runs = compare_runs(errors={"example1": (1.5,), "unicycle": (0.6,)},
                        error_models=("uniform", "constant"), seed=3, seeds=1, cycles=6,
                        controllers=("robust-myopic",))
    assert [(r.scene, r.error_model, r.seed) for r in runs] == [
        ("example1", "uniform", 3), ("example1", "constant", None),
        ("unicycle", "uniform", 3), ("unicycle", "constant", None)]
    for run in runs:
        model = run.error_model
        if run.scene == "example1":
            own = run_example1(replace(Example1Config(), cycles=6), controller="robust",
                               error=1.5, delta=1.5, error_model=model,
                               formulation="box-socp", seed=3)
            cycle = 1.5
        else:
            own = run_unicycle(replace(UnicycleConfig(), cycles=6), controller="robust",
                               error=0.6, delta=0.6, error_model=model, seed=3)
            cycle = 4.5
        np.testing.assert_array_equal(run.record.states, own.states)
        np.testing.assert_array_equal(run.record.obs_errors, own.obs_errors)
        np.testing.assert_array_equal([c.u for c in run.record.cycles], [c.u for c in own.cycles])
        row = compare_row(run)
        assert row["controller"] == "robust-myopic" and row["delta"] == row["error"] == own.delta
        assert row["collided"] == own.collided and row["min_clearance"] == own.min_clearance
        assert row["final_distance"] == pytest.approx(
            float(np.hypot(*(own.positions[-1] - own.target))), abs=1e-12)
        assert row["arrival_cycles"] == _first_within(own, run.error + 0.5, cycle)
        ms = [c.wall_time_s * 1e3 for c in run.record.cycles]
        assert row["decision_ms_median"] == pytest.approx(np.median(ms))
        assert row["cycles"] == 6 and row["solver_failures"] == 0


@pytest.mark.extras
def test_the_nmpc_model_is_the_plant(rng):
    needs_do_mpc()
    _, ca = import_do_mpc()
    for name in ("example1", "unicycle"):
        scene = compare_scene(name)
        n, m = scene.nmpc.n_states, scene.nmpc.n_inputs
        x, u = ca.SX.sym("x", n), ca.SX.sym("u", m)
        f = ca.Function("f", [x, u], [scene.nmpc.dynamics(ca, x, u)])
        for xv, uv in zip(rng.normal(0, 5, (20, n)), rng.uniform(-1, 1, (20, m)), strict=True):
            np.testing.assert_allclose(np.array(f(xv, uv)).ravel(),
                                       scene.plant.derivative(xv, uv), rtol=1e-12, atol=1e-12)
        assert scene.nmpc.t_step == pytest.approx(3 * scene.config.eps)


def _inside_true_obstacle(scene, positions):
    """The scene's true obstacle, tested here from its definition (not the package's judge)."""
    cfg = scene.config
    rel = positions - np.asarray(cfg.obstacle_center)
    inside = np.hypot(rel[:, 0], rel[:, 1]) < cfg.obstacle_radius
    return inside & (rel[:, 1] >= 0) if scene.name == "example1" else inside


@pytest.mark.extras
def test_with_perfect_observations_the_nmpc_reaches_the_goal_without_collision():
    needs_do_mpc()
    runs = compare_runs(errors={"example1": (0.0,), "unicycle": (0.0,)},
                        cycles={"example1": 16, "unicycle": 8}, controllers=("do-mpc",))
    assert [(r.scene, r.error_model) for r in runs] == [("example1", "perfect"),
                                                       ("unicycle", "perfect")]
    for run in runs:
        rec, scene = run.record, compare_scene(run.scene)
        row = compare_row(run)
        assert not _inside_true_obstacle(scene, rec.positions).any()
        assert not row["collided"] and row["min_clearance"] > 0
        arrived = _first_within(rec, 0.5, scene.cycle_duration)
        assert arrived is not None and row["arrival_cycles"] == arrived
        assert float(np.hypot(*(rec.positions[-1] - rec.target))) < 0.5
        assert row["solver_failures"] == 0 and row["fallback_cycles"] == 0
        # one decision per cycle, held for the whole cycle
        assert len(rec.cycles) == row["cycles"] == {"example1": 16, "unicycle": 8}[run.scene]
        assert all(np.ptp(c.probe_inputs, axis=0).max() == 0 for c in rec.cycles)


@pytest.mark.extras
def test_a_failed_ipopt_solve_holds_the_input_and_is_counted(monkeypatch):
    """IPOPT limited to one iteration fails every decision: the input (zero) is held, so the
    double integrator stays at rest where it started, and every cycle is counted."""
    needs_do_mpc()
    from robust_myopic.studies import nmpc

    configure = nmpc._configure

    def one_iteration(mpc, scene):
        configure(mpc, scene)
        mpc.settings.nlpsol_opts["ipopt.max_iter"] = 1

    monkeypatch.setattr(nmpc, "_configure", one_iteration)
    (run,) = compare_runs(scenes=("example1",), errors={"example1": (0.5,)},
                          error_models=("constant",), cycles=3, controllers=("do-mpc",))
    row = compare_row(run)
    assert row["solver_failures"] == row["fallback_cycles"] == 3
    assert {c.details["return_status"] for c in run.record.cycles} == {
        "Maximum_Iterations_Exceeded"}
    assert all(c.status == "solver_error" and c.fallback == "previous" and not c.u.any()
               for c in run.record.cycles)
    np.testing.assert_array_equal(run.record.states, np.tile(Example1Config().x0,
                                                             (run.record.states.shape[0], 1)))


@pytest.mark.extras
def test_a_non_finite_observation_holds_the_input():
    needs_do_mpc()
    from robust_myopic.studies.nmpc import NMPCController

    scene = compare_scene("unicycle").nmpc
    with pytest.raises(InvalidParameterError, match="delta"):
        NMPCController(scene, -0.5)
    ctrl = NMPCController(scene, 0.0, initial_u=[0.5, 0.0])
    step = ctrl.decide(np.array([0.0, np.nan, 0.0]))
    assert step.failed and step.status == "observation_nan" and step.u.tolist() == [0.5, 0.0]
    good = ctrl.decide(np.zeros(3))
    assert good.status == "optimal" and np.all(np.isfinite(good.u)) and good.u[0] > 0


def _documented(section_marker):
    """Field names of the output-file table (docs/outputs.md) that follows ``section_marker``."""
    text = OUTPUTS.read_text().split(section_marker, 1)[1]
    table = text.split("\n\n", 2)[1]
    return {name for line in table.splitlines() if line.startswith("| `")
            for name in re.findall(r"`(\w+)`", line.split("|")[1])}


@pytest.mark.extras
def test_the_cli_writes_the_documented_files_and_both_meet_the_same_errors(tmp_path, capsys):
    needs_do_mpc()
    args = ["compare", "--out", str(tmp_path), "--example1-errors", "1.5", "--unicycle-errors",
            "0.6", "--error-model", "uniform", "--seed", "4", "--seeds", "1", "--cycles", "3"]
    assert main(args) == 0
    report = json.loads((tmp_path / "compare.json").read_text())
    assert report["command"] == "compare" and report["command_line"].endswith(" ".join(args))
    assert {"do_mpc", "casadi", "ipopt", "cpu", "cores"} <= set(report["machine"])
    assert "true model" in report["model_advantage"]
    rows = report["runs"]
    assert [(r["scene"], r["controller"]) for r in rows] == [
        ("example1", "robust-myopic"), ("example1", "do-mpc"),
        ("unicycle", "robust-myopic"), ("unicycle", "do-mpc")]
    assert {frozenset(r) for r in rows} == {frozenset(_documented("Each row of `runs`"))}
    assert {frozenset(s) for s in report["summary"]} == {
        frozenset(_documented("Each row of `summary`"))}
    for s in report["summary"]:
        group = [r for r in rows if (r["scene"], r["controller"]) == (s["scene"],
                                                                     s["controller"])]
        assert s["runs"] == len(group) == 1
        assert s["collisions"] == sum(r["collided"] for r in group)
        assert s["final_distance_max"] == max(r["final_distance"] for r in group)
    records = sorted((tmp_path / "runs").glob("*.json"))
    assert len(records) == 4
    loaded = [load_run(p.parent, p.stem) for p in records]
    for mine, theirs in (loaded[:2], loaded[2:]):  # robust-myopic, then do-mpc, per scene
        assert (mine.controller, theirs.controller) == ("robust", "do-mpc")
        np.testing.assert_array_equal(mine.obs_times, theirs.obs_times)
        np.testing.assert_array_equal(mine.obs_errors, theirs.obs_errors)
        assert np.abs(mine.obs_errors).max() > 0
        np.testing.assert_array_equal(mine.times, theirs.times)
    assert (tmp_path / "compare_paths.png").stat().st_size > 1000
    md = (tmp_path / "compare.md").read_text()
    assert "model advantage" in md and "| scene" in md
    assert "decision_ms_median" in capsys.readouterr().out
