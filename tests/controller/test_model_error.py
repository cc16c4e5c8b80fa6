"""The model-error radius against dense samples of true trajectories (plants with known
constants), its exact zero on exactly control-affine plants, and its bad input."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import (
    Box,
    FirstOrderPredictor,
    Goodness,
    InputBox,
    MechanicalPredictor,
    ProbeDesign,
    TargetDistance,
    learn,
)
from robust_myopic.errors import DimensionError, InvalidParameterError, NonFiniteError
from robust_myopic.model_error import learning_error_bound, model_error_radius
from robust_myopic.obstacles import Ball
from robust_myopic.prediction import Schedule, predict_points
from robust_myopic.problem import build_problem
from robust_myopic.side_information import SideInformation
from robust_myopic.sim.plant import ControlAffineSystem

from ..helpers import collect

GL, DAMP, GAIN = 4.0, 0.3, 0.5


def pendulum() -> tuple[ControlAffineSystem, SideInformation]:
    """θ'' = -(g/l) sin θ - c θ' + (1 + k cos θ) u: every constant is exact (a sup of |∂|)."""

    def f(x: np.ndarray) -> np.ndarray:
        return np.array([x[1], -GL * np.sin(x[0]) - DAMP * x[1]])

    def G(x: np.ndarray) -> np.ndarray:
        return np.array([[0.0], [1.0 + GAIN * np.cos(x[0])]])

    plant = ControlAffineSystem(f, G, 2, 1, rtol=1e-12, atol=1e-13)
    side = SideInformation([[0.0, 1.0], [GL, DAMP]], gain=[[0.0, 0.0], [GAIN, 0.0]],
                           blocks=[[0], [1]])
    return plant, side


def truth_at(plant, x, u, schedule: Schedule, times) -> np.ndarray:
    """True states at ``times`` under ``u + offsets[j]`` held for ``durations[j]``."""
    starts = [np.asarray(x, dtype=float)]
    for off, dur in zip(schedule.offsets, schedule.durations, strict=True):
        starts.append(plant.propagate(starts[-1], u + off, float(dur), 1)[-1])
    ends = np.cumsum(schedule.durations)
    begin = ends - schedule.durations
    out = []
    for t in times:
        seg = min(int(np.searchsorted(ends, t - 1e-12)), ends.size - 1)
        dt = float(t - begin[seg])
        out.append(plant.propagate(starts[seg], u + schedule.offsets[seg], dt, 1)[-1]
                   if dt > 1e-12 else starts[seg])
    return np.array(out)


@pytest.mark.parametrize("predictor", [MechanicalPredictor([0], [1]), FirstOrderPredictor([0])],
                         ids=["mechanical", "first-order"])
def test_radius_bounds_the_true_prediction_error_of_a_pendulum(rng, predictor):
    plant, side = pendulum()
    probes = ProbeDesign.simplex(1, 0.1)
    box = probes.decision_set(InputBox.symmetric(1.0, 1))
    eps, noise = 0.1, 0.002
    sched = Schedule(np.vstack([probes.offsets, [[0.0]]]), np.array([eps, eps, 1.0]))
    times = np.linspace(0.04, sched.total, 30)
    ratios = []
    for _ in range(8):
        ustar = box.lower + rng.random(1) * (box.upper - box.lower)
        W = probes.inputs(ustar)
        X = collect(plant, rng.normal(size=2), W, eps)  # the true probe states
        Y = X + rng.uniform(-noise, noise, size=X.shape)  # observed, inside Box(noise)
        observed = learn(Y, W, eps, probes)
        true_model = learn(X, W, eps, probes)  # = the prediction at the true z
        diff = Box([noise, noise]).difference_bounds(2)
        bound = learning_error_bound(observed, side, diff)
        rho = model_error_radius(observed, predictor, sched, times, box, side, bound,
                                 np.full(2, noise), diff, 1.0)
        pts = predict_points(true_model, predictor, sched, times)
        for u in np.linspace(box.lower, box.upper, 3):
            truth = truth_at(plant, X[-1], u, sched, times)[:, list(predictor.position)]
            err = np.linalg.norm(truth - pts.center(u[None])[0], axis=1)
            assert np.all(err <= rho), (err / rho).max()
            ratios.append(float((err / rho).max()))
    assert max(ratios) > 0.05  # the bound is not vacuous: some error reaches 5 % of it


def test_radius_is_exactly_zero_for_a_constant_plant(rng):
    side = SideInformation(np.zeros((2, 2)), blocks=[[0, 1], [2, 3]])
    probes = ProbeDesign.simplex(2, 0.1)
    W = probes.inputs(np.zeros(2))
    model = learn(rng.normal(size=(4, 4)), W, 0.5, probes)
    bound = learning_error_bound(model, side, np.full(4, 0.3))
    assert np.all(bound.H == 0.0)
    sched = Schedule.constant(2, 4.0)
    rho = model_error_radius(model, MechanicalPredictor([0, 1], [2, 3]), sched,
                             np.linspace(0.5, 4.0, 8), probes.decision_set(
                                 InputBox.symmetric(1.0, 2)), side, bound, np.full(4, 0.3),
                             np.full(4, 0.6), 1.5)
    assert np.all(rho == 0.0)


def test_double_integrator_rows_give_zero_radius_but_first_order_does_not(rng):
    """ṙ = v, v̇ = u: the mechanical predictor is exact (ρ = 0), a first-order one is not."""
    side = SideInformation([[0.0, 1.0], [0.0, 0.0]], blocks=[[0, 1], [2, 3]])
    probes = ProbeDesign.simplex(2, 0.1)
    W = probes.inputs(np.zeros(2))
    model = learn(rng.normal(size=(4, 4)), W, 0.5, probes)
    bound = learning_error_bound(model, side, np.zeros(4))
    box = probes.decision_set(InputBox.symmetric(1.0, 2))
    args = (Schedule.constant(2, 4.0), np.array([1.0, 4.0]), box, side, bound, np.zeros(4),
            np.zeros(4), 1.5)
    assert np.all(model_error_radius(model, MechanicalPredictor([0, 1], [2, 3]), *args) == 0)
    assert np.all(model_error_radius(model, FirstOrderPredictor([0, 1]), *args) > 0)


def test_problem_inflates_the_flown_path_only_by_default(rng):
    plant, side = pendulum()
    probes = ProbeDesign.simplex(1, 0.1)
    W = probes.inputs(np.zeros(1))
    X = collect(plant, np.array([0.3, 0.0]), W, 0.1)
    model = learn(X, W, 0.1, probes)
    goodness = Goodness([TargetDistance([2.0])], horizon=1.0, obstacle=Ball([5.0], 0.5),
                        continuation=0.5, margin=0.1)
    args = (model, MechanicalPredictor([0], [1]), goodness, probes, InputBox.symmetric(1.0, 1))
    plain = build_problem(*args)
    inflated = build_problem(*args, side_information=side)
    every = build_problem(*args, side_information=SideInformation(
        side.drift, side.gain, blocks=side.blocks, covers="all"))
    assert plain.metadata["model_error"]["bounded"] is False
    assert np.all(plain.model_radius == 0) and np.all(plain.check_radius == 0.1)
    flown = inflated.flown
    assert flown.sum() == 2 * 8 and not flown[-1]  # two probes × 8 samples; the point is not
    np.testing.assert_allclose(inflated.check_radius, 0.1 + inflated.model_radius)
    assert np.all(inflated.model_radius[flown] > 0) and np.all(inflated.model_radius[~flown] == 0)
    assert np.all(every.model_radius > 0)
    np.testing.assert_array_equal(every.model_radius[flown], inflated.model_radius[flown])


@pytest.mark.parametrize("kwargs,error", [
    ({"drift": -1.0, "n_states": 2}, InvalidParameterError),
    ({"drift": float("nan"), "n_states": 2}, NonFiniteError),
    ({"drift": np.zeros((3, 3)), "blocks": [[0], [1]]}, DimensionError),
    ({"drift": np.zeros((2, 2)), "blocks": [[0], [0, 1]]}, DimensionError),
    ({"drift": 1.0}, InvalidParameterError),
    ({"drift": np.zeros((2, 2)), "gain": np.ones((2, 3))}, DimensionError),
    ({"drift": np.zeros((2, 2)), "covers": "some"}, InvalidParameterError),
])
def test_bad_side_information_names_the_parameter(kwargs, error):
    with pytest.raises(error) as info:
        SideInformation(**kwargs)
    name = next(k for k in ("covers", "gain", "blocks", "drift", "n_states")
                if k in kwargs and k in str(info.value))
    assert name


def test_side_information_must_match_the_state(rng):
    side = SideInformation(1.0, n_states=3)
    probes = ProbeDesign.simplex(1, 0.1)
    model = learn(rng.normal(size=(3, 2)), probes.inputs(np.zeros(1)), 0.1, probes)
    with pytest.raises(DimensionError, match="blocks"):
        learning_error_bound(model, side, np.zeros(2))


def test_no_finite_bound_is_recorded_not_inflated(rng):
    """Constants so large that the learning-error fixed point diverges: radius 0, recorded
    as not bounded (never an infinite inflation)."""
    side = SideInformation([[0.0, 1.0], [1e3, 1e3]], blocks=[[0], [1]])
    probes = ProbeDesign.simplex(1, 0.1)
    X = collect(pendulum()[0], np.array([0.3, 0.0]), probes.inputs(np.zeros(1)), 0.1)
    model = learn(X, probes.inputs(np.zeros(1)), 0.1, probes)
    assert not learning_error_bound(model, side, np.zeros(2)).finite
    goodness = Goodness([TargetDistance([2.0])], horizon=1.0, obstacle=Ball([5.0], 0.5))
    problem = build_problem(model, MechanicalPredictor([0], [1]), goodness, probes,
                            InputBox.symmetric(1.0, 1), side_information=side)
    assert problem.metadata["model_error"]["bounded"] is False
    assert "spectral radius" in problem.metadata["model_error"]["reason"]
    assert np.all(problem.model_radius == 0) and np.all(np.isfinite(problem.check_radius))
    assert not problem.certificate(np.zeros(1)).model_error_bounded
