"""Every bad input raises a specific package error naming the parameter."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import (
    Ball,
    DimensionError,
    Goodness,
    IllConditionedProbesError,
    InputBox,
    InvalidParameterError,
    MechanicalPredictor,
    MyopicController,
    NonFiniteError,
    ObstacleRepulsion,
    ProbeDesign,
    RobustMyopicError,
    TargetDistance,
    UnknownFormulationError,
    UnknownOptionError,
    learn,
    make_solver,
)


def controller(**overrides):
    args = dict(
        goodness=Goodness([TargetDistance([0.0, 0.0])], horizon=4.0),
        input_set=InputBox.symmetric(1.0, 2),
        probes=ProbeDesign.simplex(2, 0.1),
        eps=0.5,
        predictor=MechanicalPredictor([0, 1], [2, 3]),
    )
    args.update(overrides)
    return MyopicController(**args)


def test_every_error_is_a_package_error_and_a_builtin():
    for cls in (DimensionError, InvalidParameterError, NonFiniteError, IllConditionedProbesError,
                UnknownFormulationError):
        assert issubclass(cls, RobustMyopicError) and issubclass(cls, ValueError)
    assert issubclass(UnknownOptionError, TypeError)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"eps": 0.0}, InvalidParameterError, "eps"),
        ({"eps": -1.0}, InvalidParameterError, "eps"),
        ({"eps": float("nan")}, NonFiniteError, "eps"),
        ({"formulation": "magic"}, UnknownFormulationError, "sampling"),
        ({"formulation_options": {"colour": 1}}, UnknownOptionError, "colour"),
        ({"initial_u": [0.99, 0.0]}, InvalidParameterError, "leave U"),
        ({"initial_u": [0.0, 0.0, 0.0]}, DimensionError, "initial_u"),
        ({"probes": ProbeDesign.simplex(3, 0.1)}, DimensionError, "inputs"),
        ({"predictor": MechanicalPredictor([0], [1])}, DimensionError, "predictor"),
    ],
)
def test_controller_rejects(kwargs, error, match):
    with pytest.raises(error, match=match):
        controller(**kwargs)


def test_unknown_keyword_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="colour"):
        controller(colour="red")


def test_unknown_formulation_lists_the_valid_ones():
    with pytest.raises(UnknownFormulationError, match=r"valid formulations are \[.*'sampling'"):
        make_solver("box-sdp-typo")


def test_nan_observations_raise_and_never_propagate():
    ctrl = controller()
    obs = np.zeros((4, 4))
    obs[2, 1] = np.nan
    with pytest.raises(NonFiniteError, match="observations"):
        ctrl.update(obs)
    obs[2, 1] = np.inf
    with pytest.raises(NonFiniteError, match="observations"):
        learn(obs, ctrl.probe_inputs(), 0.5)


def test_wrong_observation_shape():
    ctrl = controller()
    with pytest.raises(DimensionError, match="m \\+ 2"):
        ctrl.update(np.zeros((3, 4)))


@pytest.mark.parametrize(
    "lower, upper, match",
    [([1.0, 0.0], [0.0, 1.0], "empty or inverted"), ([0.0, 0.0], [0.0, 1.0], "empty or inverted"),
     ([], [], "at least one"), ([0.0], [1.0, 2.0], "same length"),
     ([0.0, np.nan], [1.0, 1.0], "lower")],
)
def test_bad_input_set(lower, upper, match):
    with pytest.raises(RobustMyopicError, match=match):
        InputBox(lower, upper)


def test_rank_deficient_probes_in_learning():
    W = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    with pytest.raises(IllConditionedProbesError, match="condition number"):
        learn(np.zeros((4, 2)), W, 0.5)


def test_negative_tau_and_bad_radius():
    with pytest.raises(InvalidParameterError, match="tau"):
        ObstacleRepulsion([0.0, 0.0], -1.0)
    with pytest.raises(InvalidParameterError, match="radius"):
        Ball([0.0, 0.0], 0.0)
    with pytest.raises(InvalidParameterError, match="weight"):
        TargetDistance([0.0, 0.0], weight=-2.0)


def test_goodness_dimension_mismatch_and_options():
    with pytest.raises(DimensionError, match="dimensions"):
        Goodness([TargetDistance([0.0, 0.0])], horizon=2.0, obstacle=Ball([0.0, 0.0, 0.0], 1.0))
    with pytest.raises(InvalidParameterError, match="horizon"):
        Goodness([TargetDistance([0.0, 0.0])], horizon=0.0)
    with pytest.raises(InvalidParameterError, match="tube_bound"):
        Goodness([TargetDistance([0.0, 0.0])], horizon=2.0, constraint="tube")
    with pytest.raises(UnknownOptionError, match="colour"):
        Goodness.from_options([TargetDistance([0.0, 0.0])], 2.0, None, {"colour": 1})


def test_sampling_solver_rejects_a_numerical_solver_name():
    with pytest.raises(UnknownFormulationError, match="solver"):
        make_solver("sampling", solver="CLARABEL")


def test_delta_for_a_nominal_controller_is_rejected():
    from robust_myopic.studies.scenarios import Example1Config, example1_controller

    with pytest.raises(InvalidParameterError, match="delta"):
        example1_controller(Example1Config(), "nominal", delta=1.0)
    with pytest.raises(InvalidParameterError, match="delta"):
        example1_controller(Example1Config(), "robust", delta=None)
    with pytest.raises(InvalidParameterError, match="controller"):
        example1_controller(Example1Config(), "optimistic")


def test_uncertainty_of_the_wrong_dimension_is_rejected():
    from robust_myopic import Box

    ctrl = controller(uncertainty=Box([0.1, 0.1]))
    with pytest.raises(DimensionError, match="state has 4"):
        ctrl.update(np.zeros((4, 4)))


def test_the_old_solver_options_name_still_works_and_warns():
    from robust_myopic import Goodness, InputBox, MyopicController, TargetDistance

    args = (Goodness([TargetDistance([0.0, 0.0])], horizon=1.0), InputBox.symmetric(1.0, 2),
            ProbeDesign.simplex(2, 0.1), 0.5, MechanicalPredictor([0, 1], [2, 3]))
    with pytest.warns(DeprecationWarning, match="formulation_options"):
        old = MyopicController(*args, formulation="box-socp", solver_options={"passes": 3})
    assert old.formulation_object.passes == 3
    with pytest.warns(DeprecationWarning, match="formulation_object"):
        assert old.solver is old.formulation_object
    with pytest.raises(InvalidParameterError, match="formulation_options only"):
        MyopicController(*args, solver_options={}, formulation_options={})
