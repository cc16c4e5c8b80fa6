"""The truth simulator's fields of ``robust-myopic bench`` (values, not speed)."""

from __future__ import annotations

from pathlib import Path

import pytest

from robust_myopic.jobs.bench import BenchConfig, _truth_results
from robust_myopic.sim.plant import ellipsoid_mesh
from robust_myopic.studies.bench import time_truth

from ..helpers import BENNU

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
    assert row["esa_gravity_s_per_point"] is None  # no reference given: none is imported


def test_the_package_never_imports_the_gpl_reference():
    import robust_myopic
    from robust_myopic.studies import bench

    root = Path(robust_myopic.__file__).parent
    offenders = [str(p.relative_to(root)) for p in root.rglob("*.py")
                 if "polyhedral_gravity" in p.read_text()]
    assert offenders == []
    assert "polyhedral_gravity" not in vars(bench)


def esa_reference(shape, density, points):
    """ESA polyhedral-gravity (GPL-3, test-time only) on ``points``, one thread."""
    import polyhedral_gravity as pg

    poly = pg.Polyhedron((shape.vertices, shape.faces), density=density,
                         integrity_check=pg.PolyhedronIntegrity.DISABLE)
    return lambda: pg.evaluate(poly, points, parallel=False)


@pytest.mark.extras
@pytest.mark.parametrize("body", ["default", "nolan"])
def test_gravity_per_point_beside_polyhedral_gravity(body, capsys):
    """The bench row with ESA's polyhedral-gravity timed on the same points in the same run
    (printed: the README quotes it; speed is not asserted in a unit test)."""
    pytest.importorskip("polyhedral_gravity", reason="the optional cross-check "
                        "polyhedral-gravity (GPL-3, test-time only) is not installed")
    if body == "nolan" and not BENNU.exists():
        pytest.skip("Nolan 2013 Bennu model not present")
    from robust_myopic.sim.plant import load_obj
    from robust_myopic.studies.scenarios.asteroid import AsteroidConfig, build_scene

    shape = build_scene(AsteroidConfig()).shape if body == "default" else load_obj(BENNU, "km")
    row = time_truth(shape, points=200, paths=2, repeats=3, reference=esa_reference)
    assert row["esa_gravity_s_per_point"] > 0
    with capsys.disabled():
        print(f"\n[{body}] gravity per point: package single "
              f"{row['gravity_single_s_per_point'] * 1e3:.3f} ms, batched "
              f"{row['gravity_batched_s_per_point'] * 1e3:.3f} ms, polyhedral-gravity "
              f"{row['esa_gravity_s_per_point'] * 1e3:.3f} ms (ratio single/ESA "
              f"{row['gravity_single_s_per_point'] / row['esa_gravity_s_per_point']:.2f})")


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
