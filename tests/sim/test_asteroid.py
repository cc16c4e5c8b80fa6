"""Bennu: shape checks, polyhedral gravity physics, rotating-frame dynamics, touchdown,
scenario input (the gravity cross-checks against other evaluations: test_gravity.py)."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import InvalidParameterError, MeshError
from robust_myopic.sim.plant import (
    BENNU_GM,
    BENNU_OMEGA,
    AsteroidLander,
    G,
    PointMassGravity,
    PolyhedronGravity,
    ShapeModel,
    ellipsoid_mesh,
    load_obj,
    spin_rate,
)
from robust_myopic.studies.scenarios import AsteroidConfig, build_scene

from ..helpers import BENNU

needs_bennu = pytest.mark.skipif(not BENNU.exists(), reason="Nolan 2013 Bennu model not present")


@pytest.fixture(scope="module")
def ellipsoid() -> ShapeModel:
    return ellipsoid_mesh(subdivisions=3)


@pytest.fixture(scope="module")
def bennu() -> ShapeModel:
    if not BENNU.exists():
        pytest.skip("Nolan 2013 Bennu model not present")
    return load_obj(BENNU, "km")


@pytest.fixture(params=["ellipsoid", "bennu"])
def body(request) -> ShapeModel:
    return request.getfixturevalue(request.param)


def test_far_field_potential_is_gm_over_r(body):
    gravity = PolyhedronGravity(body, GM=BENNU_GM)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(5, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    for r in (2e5, 1e6):
        U = gravity.potential(d * r)
        np.testing.assert_allclose(U, BENNU_GM / r, rtol=1e-6)


def test_laplacian_is_zero_outside_and_minus_four_pi_g_rho_inside(body):
    gravity = PolyhedronGravity(body, GM=BENNU_GM)
    rng = np.random.default_rng(1)
    d = rng.normal(size=(10, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    outside = d * 600.0
    inside = d * 50.0
    assert not body.contains(outside).any() and body.contains(inside).all()
    np.testing.assert_allclose(gravity.laplacian(outside), 0.0, atol=1e-12 * gravity.G_rho)
    np.testing.assert_allclose(gravity.laplacian(inside), -4 * np.pi * G * gravity.density,
                               rtol=1e-10)


def test_acceleration_is_the_gradient_of_the_potential(body):
    gravity = PolyhedronGravity(body, GM=BENNU_GM)
    rng = np.random.default_rng(2)
    h = 1e-3
    for x in rng.normal(size=(4, 3)) * 150 + np.array([0.0, 0.0, 320.0]):
        fd = [(gravity.potential(x + h * e) - gravity.potential(x - h * e))[0] / (2 * h)
              for e in np.eye(3)]
        np.testing.assert_allclose(gravity.acceleration(x)[0], fd, rtol=1e-6)


def test_point_mass_matches_gm_over_r():
    pm = PointMassGravity(BENNU_GM)
    U, a, _ = pm.evaluate([[3.0, 4.0, 0.0]])
    assert U[0] == pytest.approx(BENNU_GM / 5.0)
    np.testing.assert_allclose(a[0], -BENNU_GM * np.array([3.0, 4.0, 0.0]) / 125.0)


def test_jacobi_integral_is_conserved_over_1000_s(ellipsoid):
    lander = AsteroidLander(PolyhedronGravity(ellipsoid, GM=BENNU_GM), BENNU_OMEGA,
                            rtol=1e-12, atol=1e-12)
    x0 = np.array([420.0, 0.0, 60.0, 0.0, 0.09, 0.01])
    X = lander.propagate(x0, np.zeros(3), 1000.0, 40)
    J = lander.jacobi(X)
    assert np.max(np.abs(J - J[0])) <= 1e-8 * abs(J[0])
    assert not ellipsoid.contains(X[:, :3]).any()


def test_whole_interval_first_step_keeps_the_tolerance_with_a_third_of_the_evaluations(
        ellipsoid):
    """The default first step (the whole 2 s interval): DOP853's error control still holds
    the tolerance — positions agree with an rtol = 1e-13 solution — and the start-up
    steps of solve_ivp's own guess are spared (counted gravity evaluations)."""
    gravity = PolyhedronGravity(ellipsoid, GM=BENNU_GM)
    calls = []
    evaluate = gravity.evaluate

    def counted(points):
        calls.append(1)
        return evaluate(points)

    gravity.evaluate = counted  # type: ignore[method-assign]
    x0 = np.array([300.0, 40.0, 120.0, -0.05, 0.02, -0.08])
    u = np.array([1e-3, -2e-3, 5e-3])
    tight = AsteroidLander(gravity, BENNU_OMEGA, rtol=1e-13, atol=1e-12, first_step=1e-3)
    reference = tight.propagate(x0, u, 2.0, 8)
    counts = {}
    paths = {}
    for name, first in (("whole", None), ("guess", 1e-3)):
        calls.clear()
        lander = AsteroidLander(gravity, BENNU_OMEGA, first_step=first)
        paths[name] = lander.propagate(x0, u, 2.0, 8)
        counts[name] = len(calls)
    for path in paths.values():
        np.testing.assert_allclose(path[:, :3], reference[:, :3], atol=1e-9, rtol=0)
    assert counts["whole"] <= 20 < counts["guess"]
    with pytest.raises(InvalidParameterError, match="first_step"):
        AsteroidLander(gravity, BENNU_OMEGA, first_step=0.0)


def test_spin_rate_of_bennu():
    assert spin_rate(4.296057) == pytest.approx(4.0626e-4, rel=1e-4)
    with pytest.raises(InvalidParameterError, match="period"):
        spin_rate(0.0)


@needs_bennu
def test_paper_landing_site_is_on_the_nolan_surface(bennu):
    assert bennu.vertices.shape == (1348, 3) and bennu.faces.shape == (2692, 3)
    assert bennu.surface_distance([[-26.0, 0.0, 243.0]])[0] <= 0.05
    assert bennu.volume == pytest.approx(6.2266e7, rel=1e-4)


def test_touchdown_is_detected_between_integration_steps(ellipsoid):
    top = ellipsoid.ray_surface_point([0.0, 0.0, 1.0])
    # two samples 1 m above and 1 m below the surface: only the segment crosses it
    up = np.array([0.0, 0.0, 1.0])
    path = np.array([top + up, top - up])
    assert not ellipsoid.contains(path[:1])[0] and ellipsoid.contains(path[1:])[0]
    index, frac, point = ellipsoid.first_intersection(path[:-1], path[1:])
    assert index == 0 and frac == pytest.approx(0.5, abs=0.01)
    assert np.linalg.norm(point - top) < 0.05
    # and through the simulator: a constant-input drop lands with the touchdown point
    from robust_myopic.sim.simulate import run_closed_loop
    from robust_myopic.studies.scenarios import asteroid_controller

    cfg = AsteroidConfig(cycles=40)
    scene = build_scene(cfg)
    lander = AsteroidLander(scene.gravity, scene.omega)
    ctrl = asteroid_controller(cfg, scene, formulation="box-socp")
    start = np.concatenate([scene.target + 4.0 * scene.site_normal, [0.0, 0.0, -1.2]])
    rec = run_closed_loop(lander, ctrl, start, 3, position_index=[0, 1, 2],
                          target=scene.target, surface=scene.shape, obstacle=scene.obstacle)
    assert rec.status == "landed" and rec.landing_error is not None
    assert scene.shape.surface_distance(rec.positions[-1:])[0] < 0.05
    assert not scene.shape.contains(rec.positions[:-1]).any()


def write_obj(tmp_path, text):
    path = tmp_path / "mesh.obj"
    path.write_text(text)
    return path


TETRA_V = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"


def test_mesh_checks(tmp_path):
    good = TETRA_V + "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n"
    assert load_obj(write_obj(tmp_path, good), "m").volume == pytest.approx(1 / 6)
    with pytest.raises(MeshError, match="triangles"):
        load_obj(write_obj(tmp_path, TETRA_V + "f 1 2 3 4\n"), "m")
    with pytest.raises(MeshError, match="indices"):
        load_obj(write_obj(tmp_path, TETRA_V + "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 9\n"), "m")
    with pytest.raises(MeshError, match="open"):
        load_obj(write_obj(tmp_path, TETRA_V + "f 1 3 2\nf 1 2 4\nf 2 3 4\n"), "m")
    with pytest.raises(MeshError, match="inward"):
        load_obj(write_obj(tmp_path, TETRA_V + "f 1 2 3\nf 1 4 2\nf 2 4 3\nf 1 3 4\n"), "m")
    with pytest.raises(MeshError, match="winding"):
        load_obj(write_obj(tmp_path, TETRA_V + "f 1 3 2\nf 1 2 4\nf 2 4 3\nf 1 4 3\n"), "m")
    with pytest.raises(MeshError, match="malformed"):
        load_obj(write_obj(tmp_path, "v 0 0 x\n"), "m")
    with pytest.raises(MeshError, match="cannot read"):
        load_obj(tmp_path / "missing.obj", "km")
    with pytest.raises(InvalidParameterError, match="units"):
        load_obj(write_obj(tmp_path, good), "miles")


def test_scenario_bad_input(ellipsoid):
    with pytest.raises(InvalidParameterError, match="inside the body"):
        build_scene(AsteroidConfig(r0=(0.0, 0.0, 100.0)))
    with pytest.raises(InvalidParameterError, match=r"m from the surface"):
        build_scene(AsteroidConfig(target=(0.0, 0.0, 300.0)))
    with pytest.warns(UserWarning, match="does not touch the surface"):
        build_scene(AsteroidConfig(obstacle_center=(0.0, 0.0, 330.0)))
    with pytest.raises(InvalidParameterError, match="GM"):
        build_scene(AsteroidConfig(GM=-1.0))
    with pytest.raises(InvalidParameterError, match="period"):
        build_scene(AsteroidConfig(spin_period_h=0.0))
    with pytest.raises(InvalidParameterError, match="GM"):
        PolyhedronGravity(ellipsoid)


def test_liveness_fields_say_when_and_whether_a_run_landed(tmp_path, capsys):
    from dataclasses import replace

    from robust_myopic.jobs import asteroid_job
    from robust_myopic.studies.scenarios import AsteroidConfig, build_scene
    from robust_myopic.studies.scenarios import run_asteroid as run

    cfg = AsteroidConfig()
    scene = build_scene(cfg)
    landed = run(cfg, scene=scene, controller="nominal", formulation="box-socp")
    row = landed.summary()
    assert row["landed"] is True and row["time_to_land_s"] == pytest.approx(landed.times[-1])
    # independent: the recorded touchdown point lies on the body's surface
    touchdown = landed.positions[-1]
    assert scene.shape.surface_distance(touchdown[None])[0] < 0.05
    short = replace(cfg, cycles=2)
    flying = run(short, scene=scene, controller="nominal", formulation="box-socp").summary()
    assert flying["landed"] is False and flying["time_to_land_s"] is None
    report = asteroid_job(tmp_path, errors=(), formulations=("box-socp",), config=short)
    assert any("did not land" in w for w in report["warnings"])
    assert "did not land" in capsys.readouterr().err


def test_the_approach_ring_is_the_controllers_only_and_brings_a_biased_lander_to_the_site():
    from dataclasses import replace

    from robust_myopic.studies.scenarios import (
        AsteroidConfig,
        asteroid_controller,
        build_scene,
        run_asteroid,
    )

    # measured with the paper's aim at the site (aim_depth = 0; with the default aim Δ below
    # the site and no guard the ring alone does not bring this lander in)
    cfg = replace(AsteroidConfig(), approach_ring=(25.0, 15.0, 10), approach_guard=None,
                  aim_depth=0.0)
    scene = build_scene(cfg)
    ctrl = asteroid_controller(cfg, scene, "robust", delta=8.0, formulation="box-socp")
    assert len(ctrl.goodness.obstacle.pieces) == 11  # the true ball and the ring
    run = run_asteroid(cfg, scene=scene, controller="robust", error=4.0, delta=8.0,
                       formulation="box-socp")
    row = run.summary()
    assert run.obstacle == scene.obstacle.to_dict()  # the simulator's obstacle: the true ball
    # measured: 1.5 m (39 m without the ring); the paper's accuracy is a few metres
    assert row["landed"] and not row["collided"] and row["landing_error"] <= 7.0


def test_the_glideslope_guard_is_the_robust_controllers_clears_the_start_and_lands_at_the_site():
    from dataclasses import replace

    from robust_myopic.studies.scenarios import (
        AsteroidConfig,
        asteroid_controller,
        build_scene,
        run_asteroid,
    )
    from robust_myopic.studies.scenarios.asteroid import approach_guard

    cfg = replace(AsteroidConfig(), approach_guard=(2.0, 1.0, 4.0))
    scene = build_scene(cfg)
    robust = asteroid_controller(cfg, scene, "robust", delta=8.0, formulation="box-socp")
    nominal = asteroid_controller(cfg, scene, "nominal", formulation="box-socp")
    assert len(robust.goodness.obstacle.pieces) == 13  # the true ball and 12 wedges
    assert len(nominal.goodness.obstacle.pieces) == 1  # the paper's nominal controller
    # the whole consistent segment at the start (±Δ along the site normal, plus the margin)
    # is clear of the guard; 15 m below the start is inside it (its ramp passes 10.5 m below)
    guard = approach_guard(cfg, scene, 8.0)
    n = scene.site_normal
    segment = scene.r0 + np.outer(np.linspace(-8.5, 8.5, 35), n)
    assert not guard.contains(segment, inflate=cfg.margin).any()
    assert guard.contains((scene.r0 - 15.0 * n)[None])[0]
    # under a 4 m bias (Δ = 8 m) the robust lander lands at the site (measured 0.63 m; 39 m
    # without the guard), never colliding; the simulator sees the true ball only
    run = run_asteroid(cfg, scene=scene, controller="robust", error=4.0, delta=8.0,
                       formulation="box-socp")
    row = run.summary()
    assert run.obstacle == scene.obstacle.to_dict()
    assert row["landed"] and not row["collided"] and row["landing_error"] <= 2.0
    with pytest.raises(InvalidParameterError, match="approach_guard"):
        approach_guard(replace(cfg, approach_guard=(2.0, 1.0)), scene, 8.0)
    with pytest.raises(InvalidParameterError, match="slope"):
        approach_guard(replace(cfg, approach_guard=(2.0, -1.0, 4.0)), scene, 8.0)


def test_aim_depth_moves_the_robust_landing_target_below_the_site_only():
    from dataclasses import replace

    from robust_myopic.goodness import LandingTerm
    from robust_myopic.studies.scenarios.asteroid import asteroid_controller

    cfg = replace(AsteroidConfig(), aim_depth=1.0)
    scene = build_scene(cfg)

    def target(controller, delta):
        ctrl = asteroid_controller(cfg, scene, controller, delta, "box-socp")
        return next(t for t in ctrl.goodness.terms if isinstance(t, LandingTerm)).target

    # the default aim lies along the error axis (z, error_component = 2), out of the surface
    np.testing.assert_allclose(target("robust", 4.0), scene.target - [0.0, 0.0, 4.0])
    np.testing.assert_allclose(target("nominal", None), scene.target)
    assert AsteroidConfig().aim_depth == 1.0  # the default
    normal = asteroid_controller(replace(cfg, aim_axis="normal"), scene, "robust", 4.0,
                                 "box-socp")
    np.testing.assert_allclose(
        next(t for t in normal.goodness.terms if isinstance(t, LandingTerm)).target,
        scene.target - 4.0 * scene.site_normal)
    off = asteroid_controller(replace(cfg, aim_depth=0.0), scene, "robust", 4.0, "box-socp")
    np.testing.assert_allclose(
        next(t for t in off.goodness.terms if isinstance(t, LandingTerm)).target, scene.target)
    with pytest.raises(InvalidParameterError, match="aim_depth"):
        asteroid_controller(replace(cfg, aim_depth=-1.0), scene, "robust", 4.0, "box-socp")


def test_cli_rejects_a_negative_aim_depth(tmp_path, capsys):
    from robust_myopic.cli import main

    code = main(["asteroid", "--out", str(tmp_path), "--errors", "1", "--aim-depth", "-1",
                 "--formulation", "box-socp"])
    assert code == 2 and "aim_depth" in capsys.readouterr().err


def test_aim_axis_sets_the_robust_landing_frame_and_rejects_bad_axes():
    from dataclasses import replace

    from robust_myopic.goodness import LandingTerm
    from robust_myopic.studies.scenarios.asteroid import aim_axis, asteroid_controller

    cfg = AsteroidConfig()
    scene = build_scene(cfg)

    def landing(c, controller="robust"):
        ctrl = asteroid_controller(c, scene, controller, 4.0 if controller == "robust" else None,
                                   "box-socp")
        return next(t for t in ctrl.goodness.terms if isinstance(t, LandingTerm))

    np.testing.assert_allclose(landing(cfg).axis, [0.0, 0.0, 1.0])
    assert landing(replace(cfg, aim_axis="normal")).axis is None  # Euclidean, as before
    assert landing(cfg, "nominal").axis is None  # the paper's controller is unchanged
    np.testing.assert_allclose(aim_axis(replace(cfg, error_component=0), scene),
                               [-1.0, 0.0, 0.0])  # signed out of the surface (n_x < 0)
    with pytest.raises(InvalidParameterError, match="aim_axis"):
        aim_axis(replace(cfg, aim_axis="up"), scene)
    with pytest.raises(InvalidParameterError, match="error_component"):
        aim_axis(replace(cfg, error_component=4), scene)
    with pytest.raises(InvalidParameterError, match="plane"):
        aim_axis(replace(cfg, error_component=1), scene)  # y lies in this site's plane


def test_cli_aim_axis_normal_is_the_previous_aim(tmp_path):
    from robust_myopic.cli import build_parser

    args = build_parser().parse_args(["asteroid", "--aim-axis", "normal"])
    assert args.aim_axis == "normal"
    assert build_parser().parse_args(["asteroid"]).aim_axis is None


def test_a_second_horizon_pass_is_solved_exactly_when_the_landing_time_moves(monkeypatch):
    """The controller rebuilds the problem at its decision and solves again only if the
    landing time resolved there differs (recomputed here from the learned model)."""
    from dataclasses import replace

    from robust_myopic.controller import MyopicController
    from robust_myopic.studies.scenarios.asteroid import run_asteroid

    solved: list[tuple[object, object]] = []
    solve = MyopicController._solve

    def recording(self, problem):
        decision = solve(self, problem)
        solved.append((self, problem, decision))
        return decision

    monkeypatch.setattr(MyopicController, "_solve", recording)
    per_cycle: list[tuple[int, bool]] = []
    update = MyopicController.update

    def cycle(self, observations):
        start = len(solved)
        decision = update(self, observations)
        _, first, chosen = solved[start]
        again = self._problem(self.last_model, chosen.u)  # the times at the first decision
        moved = again.metadata["term_times"] != first.metadata["term_times"]
        per_cycle.append((len(solved) - start, moved))
        return decision

    monkeypatch.setattr(MyopicController, "update", cycle)
    run_asteroid(replace(AsteroidConfig(), cycles=10), controller="robust", error=2.0,
                 delta=4.0, error_model="constant", formulation="box-socp")
    assert len(per_cycle) == 10
    for count, moved in per_cycle:
        assert count == (2 if moved else 1)
    assert any(count == 1 for count, _ in per_cycle)  # the time held: one solve
