"""Model memory: the window's model set against an independent feasibility check, its
soundness on exact and nonlinear plants, the rate box, and the closed loop."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from robust_myopic import (
    Box,
    Ellipsoid,
    Goodness,
    InputBox,
    MechanicalPredictor,
    MyopicController,
    ProbeDesign,
    TargetDistance,
)
from robust_myopic.errors import InvalidParameterError
from robust_myopic.model_error import interval_error_bound, sampled_error_bound
from robust_myopic.model_memory import RateBox, WindowCycle, identify, window_samples
from robust_myopic.obstacles import Ball
from robust_myopic.sim.observation import UniformNoise
from robust_myopic.sim.plant import DoubleIntegrator, Unicycle
from robust_myopic.sim.simulate import run_closed_loop
from robust_myopic.studies.audit import audit_run
from robust_myopic.studies.scenarios.example1 import DOUBLE_INTEGRATOR
from robust_myopic.studies.scenarios.unicycle import UNICYCLE

from ..helpers import collect
from .test_model_error import pendulum

EPS = 0.5


def _window(rng, plant, x0, radii, cycles, probes, eps=EPS):
    """``cycles`` consecutive probing cycles on ``plant`` with boxes of ``radii`` about noisy
    observations; returns the window and the true latest state."""
    x = np.asarray(x0, dtype=float)
    out = []
    for _ in range(cycles):
        W = probes.inputs(rng.uniform(-0.5, 0.5, probes.n_inputs))
        X = collect(plant, x, W, eps)
        Y = X + rng.uniform(-1, 1, X.shape) * radii
        if out:  # the shared sample is the previous cycle's latest observation
            Y[0] = out[-1][1][-1]
        out.append((W, Y))
        x = X[-1]
    return [WindowCycle(W, Y - radii, Y + radii) for W, Y in out], x


def _feasible(cycles, eta, i, j, value):
    """Independent check (cvxpy + Clarabel): is there a window trajectory and a model whose
    rate at probe ``j`` of the last cycle is ``value``?"""
    inputs, lo, hi = window_samples(cycles)
    N, m = inputs.shape
    a, b, x = cp.Variable(), cp.Variable(m), cp.Variable(N + 1)
    w_j = cycles[-1].inputs[j]
    cons = [x >= lo[:, i], x <= hi[:, i], a + w_j @ b == value,
            cp.abs(x[1:] - x[:-1] - EPS * (a + inputs @ b)) <= EPS * eta]
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver=cp.CLARABEL)
    return prob.status in ("optimal", "optimal_inaccurate")


def test_model_set_ranges_are_the_extremes_of_the_feasible_set(rng):
    probes = ProbeDesign.simplex(2, 0.2)
    radii = np.array([0.3, 0.3, 0.1, 0.1])
    cycles, _ = _window(rng, DoubleIntegrator(2), [1.0, 2.0, 0.1, -0.2], radii, 4, probes)
    learned = np.array([False, False, True, True])
    mset = identify(cycles, EPS, learned, None)
    assert mset.status == "identified"
    eta = np.zeros(len(cycles) * 3)
    for i in (2, 3):
        for j in range(3):
            lo, hi = mset.rate_lower[j, i], mset.rate_upper[j, i]
            width = hi - lo
            assert width > 0
            assert _feasible(cycles, eta, i, j, lo + 1e-3 * width)
            assert _feasible(cycles, eta, i, j, hi - 1e-3 * width)
            assert not _feasible(cycles, eta, i, j, lo - 1e-2 * width - 1e-6)
            assert not _feasible(cycles, eta, i, j, hi + 1e-2 * width + 1e-6)


def test_the_truth_is_inside_and_the_window_narrows_the_model(rng):
    """Double integrator (exact model): the true accelerations u + Δu_j and the true latest
    state are inside the ranges; 8 cycles give narrower rates than 2 on average."""
    probes = ProbeDesign.simplex(2, 0.2)
    radii = np.array([0.3, 0.3, 0.1, 0.1])
    learned = np.array([False, False, True, True])
    widths = {2: [], 8: []}
    for _ in range(10):
        for n_cycles in widths:
            cycles, x_true = _window(rng, DoubleIntegrator(2), rng.normal(size=4), radii,
                                     n_cycles, probes)
            mset = identify(cycles, EPS, learned, None)
            truth = cycles[-1].inputs  # F = (v, u): the velocity rows' derivative is the input
            assert np.all(mset.rate_lower[:, 2:] <= truth + 1e-9)
            assert np.all(truth <= mset.rate_upper[:, 2:] + 1e-9)
            assert np.all(mset.latest_lower[2:] <= x_true[2:] + 1e-9)
            assert np.all(x_true[2:] <= mset.latest_upper[2:] + 1e-9)
            widths[n_cycles].append(float(np.mean(mset.rate_upper - mset.rate_lower)))
    assert np.mean(widths[8]) < 0.6 * np.mean(widths[2])


def test_the_learning_error_bound_keeps_a_nonlinear_window_sound(rng):
    """Pendulum: with its Lipschitz constants the true derivative F(x̄, w_j) is inside the
    ranges in every window; without them (constant f, G assumed) it leaves them in some."""
    plant, side = pendulum()
    probes = ProbeDesign.simplex(1, 0.1)
    radii = np.array([0.002, 0.002])
    learned = np.array([False, True])
    lost = 0
    for _ in range(12):
        cycles, x_true = _window(rng, plant, [rng.uniform(-1, 1), 0.0], radii, 5, probes, 0.1)
        truth = np.array([plant.derivative(x_true, w)[1] for w in cycles[-1].inputs])
        with_side = identify(cycles, 0.1, learned, side)
        assert with_side.status == "identified"
        assert np.all(with_side.rate_lower[:, 1] <= truth + 1e-9)
        assert np.all(truth <= with_side.rate_upper[:, 1] + 1e-9)
        plain = identify(cycles, 0.1, learned, None)
        lost += plain.status == "empty" or bool(
            np.any(truth < plain.rate_lower[:, 1] - 1e-9)
            or np.any(truth > plain.rate_upper[:, 1] + 1e-9))
    assert lost >= 3


def _true_window(rng, plant, x0, radii, cycles, probes, eps, base):
    """Like :func:`_window` about the base input ``base``, also returning every true sample
    (oldest first)."""
    x = np.asarray(x0, dtype=float)
    states, inputs = [x.copy()], []
    for _ in range(cycles):
        W = probes.inputs(np.asarray(base) + rng.uniform(-0.2, 0.2, probes.n_inputs))
        for w in W:
            x = plant.propagate(x, w, eps, 4)[-1]
            states.append(x.copy())
            inputs.append(w)
    X = np.array(states)
    Y = X + rng.uniform(-1, 1, X.shape) * radii
    return np.array(inputs), X, Y - radii, Y + radii


@pytest.mark.parametrize("which", ["unicycle", "pendulum"])
def test_the_sampled_bound_holds_and_beats_the_accumulated_one_for_a_known_heading(rng, which):
    """The per-interval bound from the sample sets bounds ``‖Q_k - F(x̄, w_k)‖`` per block on
    the true trajectory (true quotients and the true derivative at the latest state, computed
    from the plant); on the unicycle, whose heading is known to 0.01 rad while the probes turn
    it back and forth, it is tighter than the bound accumulated along the window."""
    if which == "unicycle":
        plant, side, eps = Unicycle(8.0), UNICYCLE, 1.0
        radii = np.array([0.6, 0.6, 0.01])
        probes, x0, base = ProbeDesign.simplex(2, 0.8), [0.0, 0.0, 0.3], [0.8, 0.0]
    else:
        (plant, side), eps = pendulum(), 0.1
        radii = np.array([0.002, 0.002])
        probes, x0, base = ProbeDesign.simplex(1, 0.1), [0.5, 0.0], [0.0]
    ratios = []
    for _ in range(6):
        inputs, X, lo, hi = _true_window(rng, plant, x0, radii, 8, probes, eps, base)
        H = sampled_error_bound(inputs, lo, hi, eps, side)
        assert np.all(np.isfinite(H))
        Q = np.diff(X, axis=0) / eps
        F = np.array([plant.derivative(X[-1], w) for w in inputs])
        err = side.block_norms(Q - F)
        assert np.all(err <= H + 1e-9)
        mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
        acc = interval_error_bound(inputs, (np.diff(mid, axis=0) / eps).T, eps, side,
                                   (rad[1:] + rad[:-1]).max(axis=0))
        if acc.finite:
            assert np.all(err <= acc.H + 1e-9)
            ratios.append(float(H.sum() / acc.H.sum()))
    if which == "unicycle":
        assert ratios and max(ratios) < 0.5


def test_rate_box_generator_moves_each_quotient_alone(rng):
    latest = np.array([0.2, 0.0, 0.1])
    rates = np.abs(rng.normal(size=(3, 3)))
    rates[1, 2] = 0.0
    box = RateBox(latest, rates, 0.5)
    gen = box.generator(3, 4)
    assert gen.n_uncertain == 2 + 8
    for z in rng.uniform(-1, 1, size=(20, gen.n_uncertain)):
        d = (gen.T @ z).reshape(4, 3)
        assert box.contains(d)
        assert np.all(np.abs(np.diff(d, axis=0) / 0.5) <= rates + 1e-12)
    d = np.zeros((4, 3))
    d[-1, 1] = 1e-3  # a component known exactly
    assert not box.contains(d)
    np.testing.assert_allclose(box.sample_bounds(3), latest + 0.5 * rates.sum(axis=0))


def test_window_bound_of_one_cycle_is_the_learning_bound(rng):
    from robust_myopic import learn
    from robust_myopic.model_error import learning_error_bound

    plant, side = pendulum()
    probes = ProbeDesign.simplex(1, 0.1)
    W = probes.inputs(np.zeros(1))
    model = learn(collect(plant, np.array([0.4, 0.1]), W, 0.1), W, 0.1, probes)
    one = learning_error_bound(model, side, np.full(2, 0.01))
    same = interval_error_bound(W, model.quotients, 0.1, side, np.full(2, 0.01))
    np.testing.assert_array_equal(one.H, same.H)


def _run(memory, window, seed=0):
    obstacle = Ball([5.0, 0.5], 1.5)
    radii = [1.0, 1.0, 0.05, 0.05]
    goodness = Goodness([TargetDistance([0.0, 0.0])], horizon=4.0, obstacle=obstacle,
                        path_check=True, margin=0.1)
    ctrl = MyopicController(goodness, InputBox.symmetric(1.0, 2), ProbeDesign.simplex(2, 0.1),
                            EPS, MechanicalPredictor([0, 1], [2, 3]), formulation="box-socp",
                            uncertainty=Box(radii), side_information=DOUBLE_INTEGRATOR,
                            memory=memory, model_window=window)
    rec = run_closed_loop(DoubleIntegrator(2), ctrl, [10.0, 1.0, 0.0, 0.0], 40,
                          position_index=[0, 1], target=[0.0, 0.0], obstacle=obstacle,
                          observation=UniformNoise(radii, seed=seed),
                          labels={"controller": "robust"})
    rec.audit = audit_run(rec, DoubleIntegrator(2)).summary()
    return rec


def test_closed_loop_noisy_velocity_arrives_only_with_model_memory():
    """iid noise on position (1 m) and velocity (5 cm/s): one-cycle learning never brings the
    double integrator home; eight cycles of model memory with state memory do — every run
    safe, its errors in the set and its truth inside every certified set."""
    plain = _run(False, 1)
    window = _run(True, 8)
    assert plain.final_distance > 5.0
    assert window.final_distance < 1.0
    for rec in (plain, window):
        assert not rec.collided
        assert rec.delta_covers_error is True and rec.audit["audit_inside_fraction"] == 1.0
    sets = [c.consistent_set["model_set"] for c in window.cycles[1:]]
    assert all(s["status"] == "identified" and s["cycles"] == min(8, k + 2)
               for k, s in enumerate(sets))


@pytest.mark.parametrize("kwargs,match", [
    ({"model_window": 0, "uncertainty": Box([0.1, 0.1])}, "model_window"),
    ({"model_window": 2.5, "uncertainty": Box([0.1, 0.1])}, "model_window"),
    ({"model_window": 3, "uncertainty": Ellipsoid.ball(0.1, 2)}, "needs a Box"),
])
def test_bad_model_window_names_the_fix(kwargs, match):
    goodness = Goodness([TargetDistance([0.0])], horizon=2.0)
    with pytest.raises(InvalidParameterError, match=match):
        MyopicController(goodness, InputBox.symmetric(1.0, 1), ProbeDesign.simplex(1, 0.1), 0.1,
                         MechanicalPredictor([0], [1]), **kwargs)
