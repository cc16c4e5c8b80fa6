"""The consistent set's memory: the propagated interval against brute force, the intersection,
soundness with and without the model-error bound, and its bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from robust_myopic import (
    Box,
    Ellipsoid,
    FirstOrderPredictor,
    Goodness,
    InputBox,
    MechanicalPredictor,
    MyopicController,
    ProbeDesign,
    TargetDistance,
    learn,
)
from robust_myopic.errors import InvalidParameterError
from robust_myopic.memory import Prior, intersect, predict_states, propagate
from robust_myopic.prediction import Schedule
from robust_myopic.sim.observation import UniformNoise
from robust_myopic.sim.plant import DoubleIntegrator
from robust_myopic.sim.record import load_run
from robust_myopic.sim.simulate import run_closed_loop

from .test_model_error import pendulum


def _learned_path(Y, W, eps, probes, predictor, u, times):
    """Brute force: learn from ``Y``, then integrate the learned model segment by segment
    (constant derivative per probe, exact for piecewise-constant rates)."""
    model = learn(Y, W, eps, probes)
    x = Y[-1].copy()
    out, t = [x.copy()], 0.0
    for off in probes.offsets:
        v = model.derivative(u + off)
        if isinstance(predictor, MechanicalPredictor):
            pos, vel = list(predictor.position), list(predictor.velocity)
            a = v[vel]
            rest = [i for i in range(x.size) if i not in pos]
            x[pos] = x[pos] + eps * x[vel] + 0.5 * eps**2 * a
            x[rest] = x[rest] + eps * v[rest]
        else:
            x = x + eps * v
        t += eps
        out.append(x.copy())
    assert np.allclose(times, eps * np.arange(len(out)))
    return np.array(out)


@pytest.mark.parametrize("predictor", [MechanicalPredictor([0, 1], [2, 3]),
                                       FirstOrderPredictor([0, 1])],
                         ids=["mechanical", "first-order"])
def test_propagated_interval_equals_vertex_enumeration(rng, predictor):
    """The prediction is affine in the perturbation: its interval over a box is attained at
    the box's vertices, so enumerating them is the exact brute-force answer."""
    probes = ProbeDesign.simplex(2, 0.2)
    eps, u = 0.5, np.array([0.3, -0.4])
    W = probes.inputs(np.zeros(2))
    Y = rng.normal(size=(4, 4))
    radii = np.abs(rng.normal(size=(4, 4))) * 0.1
    radii[:, 0] = 0.0  # a known component
    box = Box(radii)
    model = learn(Y, W, eps, probes)
    gen = box.generator(4, 4)
    times = eps * np.arange(4)
    sched = Schedule(probes.offsets, np.full(3, eps))
    center, half = predict_states(model, predictor, sched, times, u, gen.T, gen.blocks)
    corners = []
    for signs in itertools.product((-1.0, 1.0), repeat=gen.n_uncertain):
        d = (gen.T @ np.array(signs)).reshape(4, 4)
        corners.append(_learned_path(Y + d, W, eps, probes, predictor, u, times))
    corners = np.array(corners)
    np.testing.assert_allclose(center - half, corners.min(axis=0), atol=1e-10)
    np.testing.assert_allclose(center + half, corners.max(axis=0), atol=1e-10)


def test_intersection_of_intervals():
    obs = np.array([[0.0, 1.0], [2.0, 3.0]])
    rad = np.array([[1.0, 0.0], [1.0, 0.5]])
    prior = Prior(lower=np.array([[0.5, 0.0], [1.5, 3.4]]),
                  upper=np.array([[3.0, 2.0], [2.1, 9.0]]), model_error=np.zeros((2, 2)),
                  bounded=True)
    cset = intersect(obs, rad, prior)
    assert cset.status == "intersected"
    np.testing.assert_allclose(cset.centers, [[0.75, 1.0], [1.8, 3.45]])
    np.testing.assert_allclose(cset.radii, [[0.25, 0.0], [0.3, 0.05]])
    assert cset.contains(np.array([[0.6, 1.0], [2.05, 3.42]]))
    assert not cset.contains(np.array([[0.4, 1.0], [2.05, 3.42]]))  # in the box, not the prior
    s = cset.summary()
    assert s["width_before"] == [2.0, 1.0] and s["width_after"] == pytest.approx([0.6, 0.1])
    disjoint = Prior(prior.lower + 10.0, prior.upper + 10.0, prior.model_error, True)
    empty = intersect(obs, rad, disjoint)
    assert empty.status == "empty"  # an assumption is false: the observation box is kept
    np.testing.assert_array_equal(empty.radii, rad)
    assert intersect(obs, rad, None).status == "memoryless"


def _pendulum_run(side, memory=True, noise=0.002, cycles=60):
    plant, _ = pendulum()
    goodness = Goodness([TargetDistance([1.5])], horizon=2.0)
    ctrl = MyopicController(goodness, InputBox.symmetric(1.0, 1), ProbeDesign.simplex(1, 0.1),
                            0.1, MechanicalPredictor([0], [1]), formulation="box-socp",
                            uncertainty=Box([noise, noise]), side_information=side,
                            memory=memory)
    return run_closed_loop(plant, ctrl, [0.3, 0.0], cycles, position_index=[0], target=[1.5],
                           observation=UniformNoise([noise, noise], seed=1),
                           labels={"controller": "robust"})


def test_memory_is_unsound_without_the_model_error_bound_and_sound_with_it():
    """A pendulum (not control-affine over a cycle): the intersection without the bound loses
    the truth in some cycles (and proves itself empty in others); with the pendulum's exact
    Lipschitz constants the truth is inside the set in every cycle."""
    _, side = pendulum()
    without = _pendulum_run(None)
    with_bound = _pendulum_run(side)
    lost = [not c.errors_in_set for c in without.cycles]
    assert sum(lost) >= 3
    assert any(c.consistent_set["status"] == "empty" for c in without.cycles)
    assert all(c.errors_in_set for c in with_bound.cycles)
    statuses = [c.consistent_set["status"] for c in with_bound.cycles]
    assert statuses[0] == "memoryless" and set(statuses[1:]) == {"intersected"}
    assert with_bound.delta_covers_error is True and without.delta_covers_error is False


def test_memory_narrows_the_set_on_an_exact_model_and_keeps_the_truth(tmp_path):
    """A double integrator (the learned model is exact, ρ = 0): under iid noise the set is
    narrower than the observation box and always holds the truth; the record round-trips."""
    from robust_myopic.studies.scenarios.example1 import DOUBLE_INTEGRATOR

    goodness = Goodness([TargetDistance([0.0, 0.0])], horizon=4.0)
    ctrl = MyopicController(goodness, InputBox.symmetric(1.0, 2), ProbeDesign.simplex(2, 0.1),
                            0.5, MechanicalPredictor([0, 1], [2, 3]), formulation="box-socp",
                            uncertainty=Box([1.0, 1.0, 0.0, 0.0]),
                            side_information=DOUBLE_INTEGRATOR, memory=True)
    rec = run_closed_loop(DoubleIntegrator(2), ctrl, [10.0, 5.0, 0.0, 0.0], 30,
                          position_index=[0, 1], target=[0.0, 0.0],
                          observation=UniformNoise([1.0, 1.0, 0.0, 0.0], seed=3),
                          labels={"controller": "robust"})
    assert all(c.errors_in_set for c in rec.cycles)
    after = [c.consistent_set["width_after"][0] for c in rec.cycles[5:]]
    assert max(after) < 2.0 and np.mean(after) < 1.0  # the box alone is 2 m wide
    rec.save(tmp_path, "run")
    back = load_run(tmp_path, "run")
    assert back.cycles[-1].consistent_set == rec.cycles[-1].consistent_set


def test_reset_forgets_the_carried_set(rng):
    goodness = Goodness([TargetDistance([0.0])], horizon=2.0)
    probes = ProbeDesign.simplex(1, 0.1)
    ctrl = MyopicController(goodness, InputBox.symmetric(1.0, 1), probes, 0.1,
                            MechanicalPredictor([0], [1]), formulation="sampling",
                            uncertainty=Box([0.1, 0.1]), memory=True)
    W = ctrl.probe_inputs()
    plant = DoubleIntegrator(1)
    from ..helpers import collect

    X = collect(plant, np.array([1.0, 0.0]), W, 0.1)
    ctrl.update(X)
    assert ctrl.last_set is not None and ctrl.last_set.status == "memoryless"
    X2 = collect(plant, X[-1], ctrl.probe_inputs(), 0.1)
    ctrl.update(X2)
    assert ctrl.last_set.status == "intersected"
    ctrl.reset_memory()
    assert ctrl.last_set is None
    ctrl.update(collect(plant, X2[-1], ctrl.probe_inputs(), 0.1))
    assert ctrl.last_set.status == "memoryless"


def test_propagate_widens_by_the_model_error_bound(rng):
    plant, side = pendulum()
    probes = ProbeDesign.simplex(1, 0.1)
    W = probes.inputs(np.zeros(1))
    from ..helpers import collect

    X = collect(plant, np.array([0.3, 0.2]), W, 0.1)
    model = learn(X, W, 0.1, probes)
    cset = intersect(X, np.full((3, 2), 0.01), None)
    args = (model, MechanicalPredictor([0], [1]), probes, np.zeros(1), cset)
    plain = propagate(*args, None, InputBox.symmetric(1.0, 1))
    wide = propagate(*args, side, InputBox.symmetric(1.0, 1))
    assert not plain.bounded and wide.bounded and np.all(plain.model_error == 0)
    assert np.all(wide.model_error[1:] > 0) and np.all(wide.model_error[0] == 0)
    np.testing.assert_allclose(wide.upper - plain.upper, wide.model_error)
    # sample 0 of the next cycle is this cycle's latest sample, unchanged
    np.testing.assert_allclose(wide.lower[0], X[-1] - 0.01)


@pytest.mark.parametrize("kwargs,match", [
    ({"memory": "yes", "uncertainty": Box([0.1, 0.1])}, "memory must be True or False"),
    ({"memory": True, "uncertainty": Ellipsoid.ball(0.1, 2)}, "needs a Box"),
    ({"memory": True, "uncertainty": None}, "needs a Box"),
])
def test_bad_memory_arguments_name_the_fix(kwargs, match):
    goodness = Goodness([TargetDistance([0.0])], horizon=2.0)
    with pytest.raises(InvalidParameterError, match=match):
        MyopicController(goodness, InputBox.symmetric(1.0, 1), ProbeDesign.simplex(1, 0.1), 0.1,
                         MechanicalPredictor([0], [1]), **kwargs)
