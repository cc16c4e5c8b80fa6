"""A robust run whose Δ is below the true error bound says it has no guarantee."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace

import pytest

from robust_myopic import GuaranteeWarning
from robust_myopic.cli import main
from robust_myopic.studies.campaign import aggregate
from robust_myopic.studies.scenarios import Example1Config, run_example1
from robust_myopic.studies.scenarios.common import guarantee_note

SHORT = replace(Example1Config(), cycles=3)


@pytest.mark.parametrize("controller, error, delta, lost", [
    ("robust", 1.0, 0.5, True), ("robust", 1.0, 1.0, False), ("robust", 1.0, 1.5, False),
    ("nominal", 1.0, None, False), ("robust", 0.0, 0.0, False),
])
def test_guarantee_note_only_for_robust_runs_with_delta_below_e(controller, error, delta, lost):
    note = guarantee_note(controller, error, delta)
    assert (note is not None) == lost
    if lost:
        assert "delta >= e" in note and "0.5" in note and "1" in note


def test_run_warns_and_the_record_says_delta_does_not_cover_e():
    with pytest.warns(GuaranteeWarning, match="delta >= e"):
        rec = run_example1(SHORT, controller="robust", error=1.0, delta=0.5)
    assert rec.summary()["delta_covers_error"] is False
    with warnings.catch_warnings():
        warnings.simplefilter("error", GuaranteeWarning)  # Δ >= e: no warning
        covered = run_example1(SHORT, controller="robust", error=1.0, delta=1.5)
        nominal = run_example1(SHORT, controller="nominal", error=1.0)
    assert covered.summary()["delta_covers_error"] is True
    assert nominal.summary()["delta_covers_error"] is None
    rows = aggregate([{"results": [rec.summary(), covered.summary(), nominal.summary()]}])
    robust = next(g for g in rows if g["controller"] == "robust")
    assert robust["runs"] == 2 and robust["runs_without_guarantee"] == 1


def test_example1_cli_warns_on_delta_below_e_and_records_it(tmp_path, capsys, monkeypatch):
    import robust_myopic.jobs.example1 as job

    monkeypatch.setattr(job, "Example1Config", lambda: SHORT)
    assert main(["example1", "--errors", "1", "--delta-ratio", "0.5", "--out",
                 str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and "delta = 0.5 m" in err and "e = 1 m" in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["warnings"]) == 1 and "delta >= e" in summary["warnings"][0]
    robust = next(r for r in summary["runs"] if r["controller"] == "robust")
    assert robust["delta_covers_error"] is False
    # with the paper's ratio there is no warning
    assert main(["example1", "--errors", "1", "--out", str(tmp_path)]) == 0
    assert "warning" not in capsys.readouterr().err
    assert json.loads((tmp_path / "summary.json").read_text())["warnings"] == []
