"""Observation-error models never exceed their stated bound; a model that does raises."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robust_myopic import (
    Adversarial,
    ConstantBias,
    InvalidParameterError,
    RandomWalk,
    UniformNoise,
    make_error_model,
)
from robust_myopic.sim.observation import ObservationModel

bounds = st.lists(st.floats(0.0, 5.0), min_size=2, max_size=4)


@settings(max_examples=40, deadline=None)
@given(bound=bounds, seed=st.integers(0, 2**31 - 1), step=st.floats(0.01, 2.0))
def test_random_models_stay_within_bound(bound, seed, step):
    b = np.array(bound)
    n = b.size
    for model in (UniformNoise(b, seed=seed), RandomWalk(b, step=step, seed=seed),
                  Adversarial(b, np.zeros(2), [0, 1])):
        rng = np.random.default_rng(seed)
        for t in range(60):
            x = rng.normal(size=n) * 10
            y, e = model.observe(float(t), x)
            assert np.all(np.abs(e) <= b * (1 + 1e-12) + 1e-15)
            np.testing.assert_allclose(y, x + e)


@settings(max_examples=20, deadline=None)
@given(offset=st.lists(st.floats(-5.0, 5.0), min_size=1, max_size=4))
def test_constant_bias_is_constant_and_bounded(offset):
    model = ConstantBias(offset)
    errs = [model.observe(float(t), np.zeros(len(offset)))[1] for t in range(5)]
    np.testing.assert_array_equal(np.array(errs), np.tile(offset, (5, 1)))


def test_random_models_are_reproducible_from_the_seed():
    a = UniformNoise([1.0, 2.0], seed=7)
    b = UniformNoise([1.0, 2.0], seed=7)
    ea = [a.observe(0.0, np.zeros(2))[1] for _ in range(5)]
    b.observe(0.0, np.zeros(2))
    b.reset()
    eb = [b.observe(0.0, np.zeros(2))[1] for _ in range(5)]
    np.testing.assert_array_equal(ea, eb)
    assert a.to_dict()["seed"] == 7


def test_adversarial_points_away_from_the_obstacle():
    model = Adversarial([1.0, 2.0, 0.0], center=[50.0, 0.0], components=[0, 1])
    _, e = model.observe(0.0, np.array([60.0, 10.0, 0.0]))
    np.testing.assert_array_equal(e, [1.0, 2.0, 0.0])


def test_a_model_exceeding_its_bound_raises():
    class Broken(ObservationModel):
        name = "broken"

        def _error(self, t, x_true):
            return 2 * self.bound

    with pytest.raises(InvalidParameterError, match="outside its bound"):
        Broken([1.0]).observe(0.0, np.zeros(1))


def test_unknown_error_model():
    with pytest.raises(InvalidParameterError, match="valid error models"):
        make_error_model("gaussian", [1.0])


def test_adversarial_against_a_half_space_needs_no_centre():
    """Issue 31: a ceiling ``z >= 5`` (normal +z into it) is made to look farther by observing
    z lower by the bound, every sample; exactly one of centre and normal is required."""
    model = make_error_model("adversarial", [0.0, 0.5], components=[1], normal=[2.0])
    for z in (0.0, 4.9, 7.0):
        _, e = model.observe(0.0, np.array([1.0, z]))
        np.testing.assert_array_equal(e, [0.0, -0.5])
    assert model.to_dict()["normal"] == [2.0] and "center" not in model.to_dict()
    with pytest.raises(InvalidParameterError, match="exactly one of center"):
        Adversarial([1.0], components=[0])
    with pytest.raises(InvalidParameterError, match="exactly one of center"):
        Adversarial([1.0], [0.0], [0], normal=[1.0])
    with pytest.raises(InvalidParameterError, match="must not be zero"):
        Adversarial([1.0], components=[0], normal=[0.0])
    with pytest.raises(InvalidParameterError, match="needs components"):
        make_error_model("adversarial", [1.0], normal=[1.0])
