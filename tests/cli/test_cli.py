"""The CLI writes a valid summary.json (schema of the foundation issue)."""

from __future__ import annotations

import json
import os

import pytest

from robust_myopic.cli import build_parser, main
from robust_myopic.solvers import formulations_tagged

CONIC = formulations_tagged("conic")
#: What validate and bench run by default: the exact reference, then every conic formulation.
EVERY = (*formulations_tagged("exact"), *CONIC)

RUN_FIELDS = {
    "scenario", "controller", "formulation", "error", "delta", "collided", "min_clearance",
    "final_distance", "landing_error", "cycles", "fallback_cycles", "solve_time_median_s",
    "solve_time_p95_s",
}


def test_example1_cli_writes_summary_and_meets_acceptance(tmp_path, capsys):
    previous = os.umask(0o022)
    try:
        assert main(["example1", "--out", str(tmp_path)]) == 0
    finally:
        os.umask(previous)
    # every result file is readable by group and others, as any new file under umask 022
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) >= 4  # summary, figure, run record json + npz
    assert {oct(p.stat().st_mode & 0o777) for p in files} == {oct(0o644)}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["command"] == "example1"
    assert {"command", "version", "parameters", "runs"} <= set(summary)
    (run,) = summary["runs"]
    assert RUN_FIELDS <= set(run)
    assert run["scenario"] == "example1" and run["controller"] == "nominal"
    assert run["collided"] is False
    assert run["min_clearance"] > 0
    assert run["final_distance"] <= 1.0
    assert (tmp_path / "example1_s1.png").stat().st_size > 1000
    assert "min_clearance" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["demo", "example1", "asteroid", "validate", "bench",
                                     "campaign", "export", "scenario", "compare"])
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([command, "--help"])
    assert exc.value.code == 0
    assert "--out" in capsys.readouterr().out


def test_cli_reports_bad_values_without_traceback(tmp_path, capsys):
    code = main(["example1", "--out", str(tmp_path), "--errors", "-1"])
    assert code == 2
    assert "errors" in capsys.readouterr().err


def test_export_refuses_the_sdp_with_its_reason(tmp_path, capsys):
    code = main(["export", "--scenario", "example1", "--formulation", "ellipsoid-sdp",
                 "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "cannot be exported" in err and "semidefinite" in err
    assert not (tmp_path / "export.json").exists()


def test_codegen_dir_needs_the_codegen_solver(tmp_path, capsys):
    code = main(["example1", "--out", str(tmp_path), "--formulation", "box-socp",
                 "--codegen-dir", str(tmp_path)])
    assert code == 2
    assert "--solver CODEGEN" in capsys.readouterr().err


def test_example1_fig_s2_outcome_from_the_cli(tmp_path):
    """Paper Fig. s2: nominal collides for every e, robust (Δ = 1.5 e) never, ends within e + 1."""
    errors = ["0.5", "1", "1.5", "2", "2.5"]
    args = ["example1", "--out", str(tmp_path), "--errors", *errors, "--delta-ratio", "1.5"]
    assert main(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    runs = [r for r in summary["runs"] if r["error"]]
    nominal = [r for r in runs if r["controller"] == "nominal"]
    robust = [r for r in runs if r["controller"] == "robust"]
    assert sorted(r["error"] for r in nominal) == [0.5, 1.0, 1.5, 2.0, 2.5]
    assert all(r["collided"] and r["min_clearance"] < 0 for r in nominal)
    for r in robust:
        assert r["delta"] == pytest.approx(1.5 * r["error"])
        assert not r["collided"] and r["min_clearance"] > 0
        assert r["final_distance"] <= r["error"] + 1.0
        assert r["error_model"] == "constant"
    assert (tmp_path / "example1_s2.png").exists()


VALIDATION_FIELDS = {
    "instances", "conservative_fraction", "unsafe_count", "gap_median", "gap_p95", "gap_max",
    "infeasible_count",
}


TOUCHDOWN_FIELDS = {
    "touchdown_instances", "touchdown_conservative_fraction", "touchdown_gap_median",
    "touchdown_gap_p95", "touchdown_error_median_m", "touchdown_error_p95_m",
    "reference_touchdown_error_median_m", "touchdown_certified_instances",
    "touchdown_certified_conservative_fraction", "touchdown_bound_median_m",
    "touchdown_bound_excess_median_m", "touchdown_bound_excess_p95_m",
}


def test_validate_cli_on_a_tiny_configuration(tmp_path):
    args = ["validate", "--out", str(tmp_path), "--instances", "4", "--example1-errors", "1.5",
            "--example1-cycles", "3", "--landing-errors", "--landing-instances", "2",
            "--model-error-instances", "3", "--squashed-instances", "2"]
    assert main(args) == 0
    report = json.loads((tmp_path / "validation.json").read_text())
    assert report["command"] == "validate" and report["problems"] == 14
    assert sorted(report["formulations"]) == sorted(CONIC)
    for name in CONIC:
        figures = report["formulations"][name]
        assert VALIDATION_FIELDS <= set(figures)
        assert figures["instances"] == 14
        assert figures["conservative_fraction"] == 1.0
        assert report["by_source"]["squashed"][name]["instances"] == 2
        assert figures["unsafe_count"] == 0
        inflated = report["by_source"]["model-error"][name]  # against the inflated set
        assert inflated["instances"] == 3 and inflated["unsafe_count"] == 0
        assert inflated["optimal_count"] == 0 or inflated["conservative_fraction"] == 1.0
        landing = report["by_source"]["landing"][name]
        assert landing["instances"] == 2 and landing["touchdown_instances"] == 2
        assert TOUCHDOWN_FIELDS <= set(landing)
        if landing["touchdown_certified_instances"]:
            assert landing["touchdown_certified_conservative_fraction"] == 1.0
    for row in report["instances_detail"]:
        if row["source"] == "landing:random":
            assert row["reference_touchdown_error_m"] >= 0.0
            for f in row["formulations"].values():
                assert f["touchdown_error_m"] >= 0.0 and f["touchdown_conservative"] is not None
                if f["status"] == "optimal":
                    assert f["touchdown_bound_m"] >= f["touchdown_error_m"] - 1e-9
                    assert f["touchdown_certified"] <= f["touchdown"] + 1e-6 * abs(f["touchdown"])
        else:
            assert row["reference_touchdown"] is None
    assert (tmp_path / "validation.png").exists() and (tmp_path / "validation.md").exists()


@pytest.mark.parametrize("formulation", CONIC)
def test_example1_fig_s2_outcome_with_each_conic_formulation(tmp_path, formulation):
    errors = ["0.5", "1", "1.5", "2", "2.5"]
    args = ["example1", "--out", str(tmp_path), "--errors", *errors, "--formulation",
            formulation]
    assert main(args) == 0
    runs = json.loads((tmp_path / "summary.json").read_text())["runs"]
    assert all(r["formulation"] == formulation for r in runs)
    errs = [r for r in runs if r["error"]]
    assert all(r["collided"] for r in errs if r["controller"] == "nominal")
    assert not any(r["collided"] for r in errs if r["controller"] == "robust")
    assert all(r["final_distance"] <= r["error"] + 1.0 for r in errs if r["controller"] == "robust")


def test_demo_writes_every_run_and_reproduces_both_effects(tmp_path):
    """The README's main command: Example 1 and the default-body landing."""
    assert main(["demo", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["command"] == "demo"
    runs = summary["runs"]
    assert {r["scenario"] for r in runs} == {"example1", "asteroid"}
    for r in runs:
        assert RUN_FIELDS <= set(r)
    ast = {(r["controller"], r["error"]): r for r in runs if r["scenario"] == "asteroid"}
    assert ast[("nominal", 0.0)]["status"] == "landed"
    assert ast[("nominal", 0.0)]["landing_error"] <= 10.0
    assert ast[("nominal", 0.0)]["landed"] is True and ast[("nominal", 0.0)]["time_to_land_s"] > 0
    assert all(r["landed"] is None and r["time_to_land_s"] is None
               for r in runs if r["scenario"] == "example1")
    assert ast[("nominal", 4.0)]["collided"]
    assert not ast[("robust", 4.0)]["collided"] and ast[("robust", 4.0)]["status"] == "landed"
    # with the glideslope guard the robust lander reaches the site (the paper's accuracy, 7 m)
    assert ast[("robust", 4.0)]["landing_error"] <= 7.0
    for name in summary["figures"]:
        assert (tmp_path / name).stat().st_size > 1000


def test_asteroid_cli_reports_a_bad_shape_path(tmp_path, capsys):
    code = main(["asteroid", "--out", str(tmp_path), "--shape", str(tmp_path / "none.obj")])
    assert code == 2
    assert "cannot read shape file" in capsys.readouterr().err


@pytest.mark.slow
def test_asteroid_paper_table_on_the_nolan_mesh(tmp_path):
    from ..helpers import BENNU

    if not BENNU.exists():
        pytest.skip("Nolan 2013 Bennu model not present")
    args = ["asteroid", "--out", str(tmp_path), "--shape", str(BENNU), "--shape-units", "km",
            "--formulation", "box-socp"]
    assert main(args) == 0
    runs = json.loads((tmp_path / "summary.json").read_text())["runs"]
    perfect = next(r for r in runs if not r["error"])
    assert perfect["status"] == "landed" and perfect["landing_error"] <= 10.0
    by = {(r["controller"], r["error"]): r for r in runs}
    assert by[("nominal", 4.0)]["collided"]
    for e in (1.0, 2.0, 3.0, 4.0):
        assert not by[("robust", e)]["collided"] and by[("robust", e)]["status"] == "landed"
        assert by[("robust", e)]["landing_error"] <= 7.0


BENCH_FIELDS = {
    "compile_s", "wall_median_s", "wall_p95_s", "solver_median_s", "floor_median_s",
    "overhead_ratio", "speedup_vs_sampling", "decision_median_s", "decision_p95_s",
    "decision_floor_ratio", "resolve_overhead_ratio",
}


def test_bench_on_a_tiny_configuration_writes_every_field(tmp_path):
    from robust_myopic.jobs.bench import BenchConfig, bench_job

    from ..helpers import BENNU

    tiny = BenchConfig(example1_cycles=2, asteroid_cycles=2, repeats=1, sampling_problems=1,
                       matched_problems=1, scaling_instances=1, inputs=(1, 2), states=(2, 4),
                       velocity_samples=(0, 1), obstacles=(1, 2))
    bench_job(tmp_path, config=tiny, echo=False)
    report = json.loads((tmp_path / "bench.json").read_text())
    families = ["example1", "asteroid", "asteroid_guard"] + (["asteroid_nolan"]
                                                             if BENNU.exists() else [])
    assert sorted(report["results"]) == sorted(families)
    for family in families:
        for name in EVERY:
            assert BENCH_FIELDS <= set(report["results"][family][name]), (family, name)
        row = report["results"][family]["box-socp"]
        assert row["overhead_ratio"] > 0
        assert row["decision_floor_ratio"] == pytest.approx(row["decision_median_s"]
                                                            / row["floor_median_s"])
    for family in families[2:]:
        row = report["results"][family]["box-socp"]
        assert row["decision_ratio_vs_asteroid"] == pytest.approx(
            row["decision_median_s"] / report["results"]["asteroid"]["box-socp"]
            ["decision_median_s"])
    for family in ("inputs", "states", "uncertain", "obstacles"):
        for name in EVERY:
            fit = report["scaling"][family][name]
            assert {"sizes", "wall_median_s", "exponent", "exp_rate"} <= set(fit)
    assert report["machine"]["cores"] == os.cpu_count()
    assert (tmp_path / "bench_growth.png").exists() and (tmp_path / "bench.md").exists()


def test_example1_memory_is_no_worse_on_width_and_distance(tmp_path):
    """Issue 30: Example 1 under uniform noise, memory on beside off — the set is narrower,
    the final distance no larger, every run safe and its truth inside the certified sets."""
    base = ["example1", "--errors", "1", "3", "--error-model", "uniform",
            "--formulation", "box-socp"]
    assert main([*base, "--out", str(tmp_path / "off")]) == 0
    assert main([*base, "--memory", "--out", str(tmp_path / "on")]) == 0
    rows = {}
    for name in ("off", "on"):
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        rows[name] = [r for r in summary["runs"] if r["controller"] == "robust"]
    assert (tmp_path / "on" / "example1_memory.png").stat().st_size > 1000
    for off, on in zip(rows["off"], rows["on"], strict=True):
        assert off["memory_cycles"] is None and on["memory_cycles"] == on["cycles"] - 1
        assert on["memory_empty_cycles"] == 0 and on["memory_width_ratio_mean"] < 0.75
        assert on["final_distance"] <= off["final_distance"]
        for r in (off, on):
            assert not r["collided"] and r["audit_inside_fraction"] == 1.0
            assert r["delta_covers_error"] is True
