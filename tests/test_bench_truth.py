"""The truth simulator's fields of ``robust-myopic bench`` (values, not speed)."""

from __future__ import annotations

import importlib.util

import pytest

from robust_myopic.jobs.bench import BenchConfig, _truth_results
from robust_myopic.sim.plant import ellipsoid_mesh
from robust_myopic.studies.bench import time_truth

from .helpers import BENNU

TRUTH_FIELDS = {
    "body", "faces", "edges", "points", "gravity_single_s_per_point",
    "gravity_batched_s_per_point", "esa_gravity_s_per_point", "first_intersection_s_per_call",
    "first_intersection_segments", "first_intersection_paths", "first_intersection_hits",
}


def test_time_truth_reports_every_field():
    shape = ellipsoid_mesh(subdivisions=1)
    row = time_truth(shape, points=4, paths=3, repeats=1)
    assert set(row) == TRUTH_FIELDS
    assert row["faces"] == 80 and row["edges"] == 120 and row["points"] == 4
    assert row["gravity_single_s_per_point"] > 0 and row["gravity_batched_s_per_point"] > 0
    assert row["first_intersection_s_per_call"] > 0
    assert 0 <= row["first_intersection_hits"] <= row["first_intersection_paths"] == 3
    has_esa = importlib.util.find_spec("polyhedral_gravity") is not None
    assert (row["esa_gravity_s_per_point"] is not None) == has_esa


def test_the_bench_times_the_default_body_and_the_nolan_mesh_when_present(tmp_path):
    tiny = BenchConfig(truth_points=2, truth_paths=1, repeats=1, truth_mesh=None)
    assert set(_truth_results(tiny)) == {"default"}
    missing = BenchConfig(truth_points=2, truth_paths=1, repeats=1,
                          truth_mesh=str(tmp_path / "none.obj"))
    assert set(_truth_results(missing)) == {"default"}
    if not BENNU.exists():
        pytest.skip("Nolan 2013 Bennu model not present")
    both = _truth_results(BenchConfig(truth_points=2, truth_paths=1, repeats=1,
                                      truth_mesh=str(BENNU)))
    assert set(both) == {"default", "nolan"} and both["nolan"]["faces"] == 2692
    assert both["default"]["faces"] == 1280
