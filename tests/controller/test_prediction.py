"""Prediction: exact flown path on a double integrator; p(u, d) = c(u) + E(u) d."""

from __future__ import annotations

import numpy as np

from robust_myopic import (
    FirstOrderPredictor,
    MechanicalPredictor,
    ProbeDesign,
    Schedule,
    learn,
    predict_points,
)
from robust_myopic.sim.plant import DoubleIntegrator, LinearSystem

from ..helpers import collect


def test_mechanical_prediction_of_flown_path_is_exact_for_double_integrator(rng):
    plant = DoubleIntegrator(2)
    probes = ProbeDesign.simplex(2, 0.2)
    eps = 0.5
    x0 = np.array([3.0, -1.0, 0.5, 0.2])
    W = probes.inputs(np.array([0.1, -0.2]))
    Y = collect(plant, x0, W, eps)
    model = learn(Y, W, eps, probes)
    pred = MechanicalPredictor([0, 1], [2, 3])
    sched = Schedule(probes.offsets, np.full(3, eps))
    times = np.linspace(0.05, 1.5, 30)
    pts = predict_points(model, pred, sched, times)
    for u in rng.uniform(-0.7, 0.7, size=(5, 2)):
        # true path under the probe sequence around u
        x = Y[-1].copy()
        true = []
        t_grid = np.arange(0, 1.5 + 1e-12, 0.05 / 1)
        states = [x]
        for j in range(3):
            seg = plant.propagate(x, u + probes.offsets[j], eps, 10)
            states.extend(seg[1:])
            x = seg[-1]
        states = np.array(states)
        tt = np.linspace(0, 1.5, states.shape[0])
        true = np.stack([np.interp(times, tt, states[:, i]) for i in (0, 1)], axis=1)
        del t_grid
        # interpolation error of the sampled truth is O(h^2); compare at sample times
        idx = np.isclose(times[:, None], tt[None], atol=1e-12).any(axis=1)
        np.testing.assert_allclose(pts.center(u)[idx], true[idx], atol=1e-9)


def test_constant_input_lookahead_is_r_plus_sw_plus_half_s2_a():
    plant = DoubleIntegrator(1)
    probes = ProbeDesign.simplex(1, 0.1)
    W = probes.inputs(np.array([0.0]))
    Y = collect(plant, [1.0, 2.0], W, 0.25)
    model = learn(Y, W, 0.25, probes)
    s = 3.0
    pts = predict_points(model, MechanicalPredictor([0], [1]), Schedule.constant(1, s), [s])
    r, w = Y[-1]
    for u in (-0.5, 0.0, 0.7):
        assert np.isclose(pts.center(np.array([u]))[0, 0], r + s * w + 0.5 * s**2 * u, atol=1e-12)


def test_first_order_prediction_exact_for_constant_linear_drift(rng):
    # x' = B u + w: constant f and g, first-order prediction is exact
    B = rng.normal(size=(3, 2))
    w = rng.normal(size=3)
    plant = LinearSystem(np.zeros((3, 3)), B, w)
    probes = ProbeDesign.simplex(2, 0.3)
    W = probes.inputs(np.zeros(2))
    Y = collect(plant, rng.normal(size=3), W, 0.4)
    model = learn(Y, W, 0.4, probes)
    pts = predict_points(model, FirstOrderPredictor([0, 1, 2]), Schedule.constant(2, 2.0), [2.0])
    u = np.array([0.3, -0.4])
    np.testing.assert_allclose(pts.center(u)[0], Y[-1] + 2.0 * (B @ u + w), atol=1e-10)


def test_perturbation_structure_matches_learning_from_perturbed_states(rng):
    m, n = 2, 4
    probes = ProbeDesign.simplex(m, 0.2)
    eps = 0.5
    W = probes.inputs(np.zeros(m))
    Y = rng.normal(size=(m + 2, n))
    pred = MechanicalPredictor([0, 1], [2, 3])
    sched = Schedule(np.vstack([probes.offsets, np.zeros(m)]), np.array([eps, eps, eps, 2.0]))
    times = np.array([0.3, 1.2, 2.9])
    base = predict_points(learn(Y, W, eps, probes), pred, sched, times)
    for _ in range(5):
        d = rng.normal(size=(m + 2, n))
        u = rng.normal(size=m)
        pert = predict_points(learn(Y + d, W, eps, probes), pred, sched, times)
        affine = base.center(u) + np.einsum("pdk,k->pd", base.generators(u), d.reshape(-1))
        np.testing.assert_allclose(pert.center(u), affine, atol=1e-10)
