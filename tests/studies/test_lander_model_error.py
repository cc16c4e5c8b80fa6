"""The lander's side information (spin rate, gravity gradient of the body model) bounds the
learned model's prediction error against the polyhedral-gravity truth over one cycle."""

from __future__ import annotations

import numpy as np

from robust_myopic import learn
from robust_myopic.model_error import learning_error_bound, model_error_radius
from robust_myopic.prediction import predict_points
from robust_myopic.sim.plant.lander import AsteroidLander
from robust_myopic.studies.scenarios.asteroid import (
    AsteroidConfig,
    asteroid_controller,
    build_scene,
    landing_side_information,
)

from ..controller.test_model_error import truth_at
from ..helpers import collect


def test_lander_radius_bounds_the_truth_over_a_cycle_and_its_continuation():
    cfg = AsteroidConfig()
    scene = build_scene(cfg)
    side = landing_side_information(cfg, scene)
    assert side.drift[1, 1] == 2 * scene.omega  # Coriolis, exact
    ctrl = asteroid_controller(cfg, scene, "robust", 4.0, "box-socp")
    plant = AsteroidLander(scene.gravity, scene.omega, rtol=1e-11, atol=1e-10)
    rng = np.random.default_rng(3)
    spec = ctrl.goodness.check_specs(ctrl.predictor, ctrl.probes, cfg.eps)[0]
    box = ctrl.decision_set
    worst = 0.0
    for trial in range(3):
        x0 = np.concatenate([scene.r0 - [40.0 * trial, 0, 20.0 * trial],
                             rng.uniform(-0.2, 0.2, 3)])
        W = ctrl.probes.inputs(box.lower + rng.random(3) * (box.upper - box.lower))
        X = collect(plant, x0, W, cfg.eps)
        model = learn(X, W, cfg.eps, ctrl.probes)
        bound = learning_error_bound(model, side, np.zeros(6))
        rho = model_error_radius(model, ctrl.predictor, spec.schedule, spec.times, box, side,
                                 bound, np.zeros(6), np.zeros(6), float(np.sqrt(3) * cfg.u_max))
        pts = predict_points(model, ctrl.predictor, spec.schedule, spec.times)
        for u in (box.lower, box.upper, box.center, np.array([box.lower[0], 0, box.upper[2]])):
            truth = truth_at(plant, X[-1], u, spec.schedule, spec.times)[:, :3]
            err = np.linalg.norm(truth - pts.center(u[None])[0], axis=1)
            assert np.all(err <= rho)
            worst = max(worst, float((err / rho).max()))
    assert worst > 0.01
