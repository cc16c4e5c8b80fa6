"""Every bad input raises a specific package error naming the parameter.

The matrix covers every public constructor, the controller's update, learning,
the scenario builders and the CLI entries. Each case asserts the specific
exception type, a message fragment naming the parameter (a case-sensitive
regular expression) and that the error is both a package error and a built-in
``ValueError`` / ``TypeError``.
"""

from __future__ import annotations

import importlib.util
import re

import numpy as np
import pytest

import robust_myopic as rm
from robust_myopic import (
    DimensionError,
    IllConditionedProbesError,
    InvalidParameterError,
    MeshError,
    NonFiniteError,
    RobustMyopicError,
    UnknownFormulationError,
    UnknownOptionError,
    UnknownSolverError,
)
from robust_myopic.cli import main
from robust_myopic.sim.plant import (
    AsteroidLander,
    DoubleIntegrator,
    LinearSystem,
    PointMassGravity,
    PolyhedronGravity,
    ShapeModel,
    ellipsoid_mesh,
    load_obj,
    spin_rate,
)
from robust_myopic.solvers.exact.sampling import SamplingSolver
from robust_myopic.studies.scenarios import Example1Config, example1_controller
from robust_myopic.studies.theory import theorem1_bound

NAN = float("nan")
INF = float("inf")
P2 = rm.MechanicalPredictor([0, 1], [2, 3])
G2 = [rm.TargetDistance([0, 0])]


def ctrl(**kw):
    args = dict(goodness=rm.Goodness(G2, horizon=2.0), input_set=rm.InputBox.symmetric(1.0, 2),
                probes=rm.ProbeDesign.simplex(2, 0.1), eps=0.5, predictor=P2)
    args.update(kw)
    return rm.MyopicController(**args)


def observations(value=0.0, rows=4):
    """``rows`` observed 4-D states, all zero except entry [2, 1] = ``value``."""
    obs = np.zeros((rows, 4))
    obs[2, 1] = value
    return obs


def test_every_error_is_a_package_error_and_a_builtin():
    for cls in (DimensionError, InvalidParameterError, NonFiniteError, IllConditionedProbesError,
                UnknownFormulationError, UnknownSolverError, MeshError):
        assert issubclass(cls, RobustMyopicError) and issubclass(cls, ValueError)
    assert issubclass(UnknownOptionError, RobustMyopicError)
    assert issubclass(UnknownOptionError, TypeError)


CASES = [
    # input set and probes
    ("InputBox inverted", lambda: rm.InputBox([1, 1], [0, 2]), InvalidParameterError,
     r"U is empty or inverted in component\(s\) \[0\]"),
    ("InputBox degenerate", lambda: rm.InputBox([0, 0], [0, 1]), InvalidParameterError,
     r"U is empty or inverted in component\(s\) \[0\]"),
    ("InputBox empty", lambda: rm.InputBox([], []), DimensionError,
     r"at least one input \(lower is empty\)"),
    ("InputBox NaN", lambda: rm.InputBox([NAN, 0], [1, 1]), NonFiniteError, "lower"),
    ("InputBox shapes", lambda: rm.InputBox([0], [1, 2]), DimensionError,
     "lower and upper must have the same length"),
    ("probe shape", lambda: rm.ProbeDesign(np.zeros((2, 2))), DimensionError, "offsets"),
    ("probe rank", lambda: rm.ProbeDesign([[0, 0], [1, 1], [2, 2]]), IllConditionedProbesError,
     "condition number"),
    ("probe inf", lambda: rm.ProbeDesign([[0, 0], [INF, 0], [0, 1]]), NonFiniteError, "offsets"),
    ("simplex size", lambda: rm.ProbeDesign.simplex(2, -1.0), InvalidParameterError, "size"),
    ("simplex m", lambda: rm.ProbeDesign.simplex(0, 1.0), InvalidParameterError, "^m must"),
    # learning, observations and prediction
    ("learn eps", lambda: rm.learn(np.zeros((4, 2)), np.eye(3)[:, :2], 0.0),
     InvalidParameterError, "eps"),
    ("learn NaN", lambda: rm.learn(np.full((4, 2), NAN), np.eye(3)[:, :2], 1.0),
     NonFiniteError, "observations"),
    ("learn inf", lambda: rm.learn(observations(INF), ctrl().probe_inputs(), 0.5),
     NonFiniteError, "observations"),
    ("learn shape", lambda: rm.learn(np.zeros((3, 2)), np.eye(3)[:, :2], 1.0),
     DimensionError, "observations"),
    ("learn rank", lambda: rm.learn(np.zeros((4, 2)), [[0, 0], [1, 1], [2, 2]], 0.5),
     IllConditionedProbesError, "condition number"),
    ("update NaN", lambda: ctrl().update(observations(NAN)), NonFiniteError, "observations"),
    ("update shape", lambda: ctrl().update(observations(rows=3)), DimensionError, r"m \+ 2"),
    ("update uncertainty dim", lambda: ctrl(uncertainty=rm.Box([0.1, 0.1])).update(
        observations()), DimensionError, "state has 4"),
    ("predictor overlap", lambda: rm.MechanicalPredictor([0, 1], [1, 2]), DimensionError,
     "overlap"),
    ("predictor name", lambda: rm.make_predictor("cubic", [0]), InvalidParameterError,
     "predictor"),
    # goodness and obstacles
    ("tau", lambda: rm.ObstacleRepulsion([0, 0], -1), InvalidParameterError, "tau"),
    ("weight zero", lambda: rm.TargetDistance([0, 0], weight=0), InvalidParameterError, "weight"),
    ("weight negative", lambda: rm.TargetDistance([0, 0], weight=-2.0), InvalidParameterError,
     "weight"),
    ("target NaN", lambda: rm.TargetDistance([NAN, 0]), NonFiniteError, "target"),
    ("horizon zero", lambda: rm.Goodness(G2, horizon=0.0), InvalidParameterError, "horizon"),
    ("horizon negative", lambda: rm.Goodness(G2, horizon=-1), InvalidParameterError, "horizon"),
    ("margin", lambda: rm.Goodness(G2, horizon=1, margin=-1), InvalidParameterError, "margin"),
    ("constraint", lambda: rm.Goodness(G2, horizon=1, constraint="maybe"),
     InvalidParameterError, "constraint"),
    ("tube without bound", lambda: rm.Goodness(G2, horizon=2.0, constraint="tube"),
     InvalidParameterError, "tube_bound"),
    ("goodness obstacle dims", lambda: rm.Goodness(G2, horizon=2.0,
                                                   obstacle=rm.Ball([0, 0, 0], 1.0)),
     DimensionError, "dimensions"),
    ("goodness options", lambda: rm.Goodness.from_options(G2, 2.0, None, {"colour": 1}),
     UnknownOptionError, "colour"),
    ("landing t_max", lambda: rm.goodness.LandingTerm([0, 0], [0, 1], 0.0),
     InvalidParameterError, "t_max"),
    ("landing normal", lambda: rm.goodness.LandingTerm([0, 0], [0, 0], 10.0),
     InvalidParameterError, "normal"),
    ("ball radius zero", lambda: rm.Ball([0, 0], 0.0), InvalidParameterError, "radius"),
    ("ball radius negative", lambda: rm.Ball([0, 0], -2), InvalidParameterError, "radius"),
    ("ball NaN", lambda: rm.Ball([NAN, 0], 2), NonFiniteError, "center"),
    ("halfball normal", lambda: rm.HalfBall([0, 0], 1, [0, 0]), InvalidParameterError, "normal"),
    ("halfspace normal", lambda: rm.HalfSpace([0, 0], 1), InvalidParameterError, "normal"),
    ("union empty", lambda: rm.Union([]), InvalidParameterError, "Union"),
    ("union dims", lambda: rm.Union([rm.Ball([0, 0], 1), rm.Ball([0, 0, 0], 1)]),
     DimensionError, "dimension"),
    # uncertainty sets and error models
    ("box radii", lambda: rm.Box([-1.0, 0]), InvalidParameterError, "radii"),
    ("box NaN", lambda: rm.Box([NAN]), NonFiniteError, "radii"),
    ("ellipsoid PSD", lambda: rm.Ellipsoid([[1, 0], [0, -1]]), InvalidParameterError,
     "semidefinite"),
    ("ellipsoid shape", lambda: rm.Ellipsoid([[1, 0, 0]]), DimensionError, "shape"),
    ("bias shape", lambda: rm.Bias([[1.0]]), DimensionError, "radii"),
    ("bias negative", lambda: rm.Bias([-1.0]), InvalidParameterError, "radii"),
    ("uniform bound", lambda: rm.UniformNoise([-1.0]), InvalidParameterError, "bound"),
    ("walk step", lambda: rm.RandomWalk([1.0], step=0), InvalidParameterError, "step"),
    ("adversarial comps", lambda: rm.Adversarial([1, 1], [0, 0], [0]), DimensionError,
     "components"),
    ("error model", lambda: rm.make_error_model("gauss", [1.0]), InvalidParameterError,
     "error model"),
    # controller and solvers
    ("controller eps zero", lambda: ctrl(eps=0), InvalidParameterError, "eps"),
    ("controller eps negative", lambda: ctrl(eps=-1.0), InvalidParameterError, "eps"),
    ("controller eps NaN", lambda: ctrl(eps=NAN), NonFiniteError, "eps"),
    ("controller eps inf", lambda: ctrl(eps=INF), NonFiniteError, "eps"),
    ("controller formulation", lambda: ctrl(formulation="qp"), UnknownFormulationError,
     r"unknown formulation 'qp'; valid formulations are \[.*'sampling'"),
    ("controller solver", lambda: ctrl(formulation="box-socp", solver="MOSEK9"),
     UnknownFormulationError, "solver 'MOSEK9'"),
    ("controller options", lambda: ctrl(formulation_options={"grid": 3}), UnknownOptionError,
     r"unknown option\(s\) \['grid'\]"),
    # the base is inside U but the probe offsets around it leave U
    ("controller initial_u", lambda: ctrl(initial_u=[0.99, 0.0]), InvalidParameterError,
     "leave U"),
    ("controller initial_u length", lambda: ctrl(initial_u=[0.0, 0.0, 0.0]), DimensionError,
     "initial_u"),
    ("controller probes dims", lambda: ctrl(probes=rm.ProbeDesign.simplex(3, 0.1)),
     DimensionError, "inputs"),
    ("controller predictor dims", lambda: ctrl(predictor=rm.MechanicalPredictor([0], [1])),
     DimensionError, "predictor"),
    ("controller passes", lambda: ctrl(horizon_passes=0), InvalidParameterError,
     "horizon_passes"),
    ("controller goodness", lambda: ctrl(goodness="G"), InvalidParameterError, "goodness"),
    ("controller uncertainty", lambda: ctrl(uncertainty=[1.0]), InvalidParameterError,
     "uncertainty"),
    ("make_formulation formulation", lambda: rm.make_formulation("box-sdp-typo"),
     UnknownFormulationError, r"valid formulations are \[.*'sampling'"),
    ("sampling numerical solver", lambda: rm.make_formulation("sampling", solver="SCS"),
     UnknownSolverError, r"solver must be None or 'CLARABEL'"),
    ("sampling option", lambda: SamplingSolver({"grid_budget": 0}), InvalidParameterError,
     "grid_budget"),
    ("sampling time_limit", lambda: SamplingSolver({"time_limit": -1}), InvalidParameterError,
     "time_limit"),
    ("conic option", lambda: rm.make_formulation("ellipsoid-sdp", {"passes": 0}),
     InvalidParameterError, "passes"),
    ("conic unknown", lambda: rm.make_formulation("box-socp", {"warm": True}), UnknownOptionError,
     "warm"),
    # scenario builders
    ("nominal with delta", lambda: example1_controller(Example1Config(), "nominal", delta=1.0),
     InvalidParameterError, "delta"),
    ("robust without delta", lambda: example1_controller(Example1Config(), "robust",
                                                         delta=None),
     InvalidParameterError, "delta"),
    ("scenario controller", lambda: example1_controller(Example1Config(), "optimistic"),
     InvalidParameterError, "controller"),
    # plants, shapes, gravity, theory
    ("linear A", lambda: LinearSystem(np.zeros((2, 3)), np.zeros((2, 1))), DimensionError,
     "A must be square"),
    ("double integrator dim", lambda: DoubleIntegrator(0), InvalidParameterError, "dim"),
    ("shape faces", lambda: ShapeModel(np.eye(4)[:, :3], np.array([[0, 1, 2, 3]])), MeshError,
     "triangles"),
    ("shape indices", lambda: ShapeModel(np.eye(4)[:, :3], np.array([[0, 1, 9]])), MeshError,
     "indices"),
    ("shape open", lambda: ShapeModel(np.eye(4)[:, :3], np.array([[0, 1, 2]])), MeshError,
     "open"),
    ("shape vertices", lambda: ShapeModel(np.eye(4), np.array([[0, 1, 2]])), MeshError,
     "vertices"),
    ("obj units", lambda: load_obj("x.obj", "inch"), InvalidParameterError, "units"),
    ("obj unreadable", lambda: load_obj("/nonexistent/x.obj", "km"), MeshError, "cannot read"),
    ("GM", lambda: PointMassGravity(0.0), InvalidParameterError, "GM"),
    ("GM polyhedron", lambda: PolyhedronGravity(ellipsoid_mesh(subdivisions=1), GM=-4.0),
     InvalidParameterError, "GM"),
    ("density", lambda: PolyhedronGravity(ellipsoid_mesh(subdivisions=1), density=0.0),
     InvalidParameterError, "density"),
    ("spin", lambda: spin_rate(-1.0), InvalidParameterError, "period"),
    ("omega", lambda: AsteroidLander(PointMassGravity(1.0), 0.0), InvalidParameterError,
     "omega"),
    ("theorem L", lambda: theorem1_bound(L=-1, M0=1, M1=1, m=1, delta=1, eps=1, Delta=0),
     InvalidParameterError, "^L must"),
    ("theorem Delta", lambda: theorem1_bound(L=1, M0=1, M1=1, m=1, delta=1, eps=1, Delta=NAN),
     NonFiniteError, "Delta"),
    # simulation
    ("cycles", lambda: rm.run_closed_loop(DoubleIntegrator(2), ctrl(), np.zeros(4), 0,
                                          position_index=[0, 1], target=[0, 0]),
     InvalidParameterError, "cycles"),
    ("x0 shape", lambda: rm.run_closed_loop(DoubleIntegrator(2), ctrl(), np.zeros(3), 2,
                                            position_index=[0, 1], target=[0, 0]),
     DimensionError, "x0"),
    ("x0 NaN", lambda: rm.run_closed_loop(DoubleIntegrator(2), ctrl(), np.full(4, NAN), 2,
                                          position_index=[0, 1], target=[0, 0]),
     NonFiniteError, "x0"),
]


@pytest.mark.parametrize("label, make, error, pattern", CASES, ids=[c[0] for c in CASES])
def test_bad_value_raises_the_specific_error_naming_the_parameter(label, make, error, pattern):
    with pytest.raises(error) as info:
        make()
    assert re.search(pattern, str(info.value)), str(info.value)
    assert isinstance(info.value, RobustMyopicError)
    assert isinstance(info.value, (ValueError, TypeError))


@pytest.mark.parametrize("make", [
    lambda: ctrl(colour=1),
    lambda: rm.Goodness(G2, horizon=1, colour=1),
    lambda: rm.Ball([0, 0], 1, colour=1),
    lambda: rm.Box([1.0], colour=1),
], ids=["MyopicController", "Goodness", "Ball", "Box"])
def test_unknown_keywords_are_type_errors_naming_them(make):
    with pytest.raises(TypeError, match="colour"):
        make()


def test_the_old_solver_options_name_still_works_and_warns():
    args = (rm.Goodness(G2, horizon=1.0), rm.InputBox.symmetric(1.0, 2),
            rm.ProbeDesign.simplex(2, 0.1), 0.5, P2)
    with pytest.warns(DeprecationWarning, match="formulation_options"):
        old = rm.MyopicController(*args, formulation="box-socp", solver_options={"passes": 3})
    assert old.formulation_object.passes == 3
    with pytest.warns(DeprecationWarning, match="formulation_object"):
        assert old.solver is old.formulation_object
    with pytest.raises(InvalidParameterError, match="formulation_options only"):
        rm.MyopicController(*args, solver_options={}, formulation_options={})


CLI_CASES = [
    (["example1", "--errors", "-2"], "errors"),
    (["example1", "--delta-ratio", "0"], "delta_ratio"),
    (["example1", "--formulation", "lp"], "formulation"),
    (["asteroid", "--errors", "-1"], "errors"),
    (["asteroid", "--formulation", "lp"], "formulation"),
    (["asteroid", "--shape", "/nonexistent/bennu.obj"], "shape file"),
    (["validate", "--instances", "-3"], "instances"),
    (["validate", "--landing-instances", "-1"], "landing_instances"),
    (["validate", "--model-error-instances", "-1"], "model_error_instances"),
    (["validate", "--squashed-instances", "-1"], "squashed_instances"),
    (["validate", "--landing-errors", "-1"], "landing_errors"),
    (["validate", "--formulations", "sampling"], "formulations"),
    (["bench", "--formulations", "lp"], "formulation"),
    (["campaign", "--scenario", "example1", "--runs", "-1"], "runs"),
    (["compare", "--scenes", "mars"], "scenes"),
    (["compare", "--example1-errors", "-1"], "errors of example1"),
    (["compare", "--scenes", "unicycle", "--example1-errors", "1"], "example1"),
    (["compare", "--seed", "-1"], "seed"),
    (["compare", "--seeds", "0"], "seeds"),
    (["compare", "--cycles", "0"], "cycles"),
    (["compare", "--controllers", "lqr"], "controllers"),
    (["compare", "--formulation", "lp"], "formulation"),
]

HAS_DASK = importlib.util.find_spec("distributed") is not None
DASK_CASE = ["campaign", "--scenario", "example1", "--runs", "1", "--executor", "dask",
             "--scheduler", "tcp://127.0.0.1:1"]


@pytest.mark.parametrize("args, name", CLI_CASES, ids=[" ".join(a) for a, _ in CLI_CASES])
def test_cli_entries_report_bad_values(args, name, tmp_path, capsys):
    code = main([*args, "--out", str(tmp_path)])
    assert code == 2
    assert name.lower() in capsys.readouterr().err.lower()


@pytest.mark.extras
@pytest.mark.skipif(not HAS_DASK, reason="needs the optional [dask] extra")
def test_cli_names_an_unreachable_dask_scheduler(tmp_path, capsys):
    assert main([*DASK_CASE, "--out", str(tmp_path)]) == 2
    assert "scheduler" in capsys.readouterr().err.lower()


@pytest.mark.skipif(HAS_DASK, reason="checks the message given when Dask is not installed")
def test_cli_names_the_missing_dask_extra(tmp_path, capsys):
    assert main([*DASK_CASE, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "executor" in err and "pip install" in err and "[dask]" in err


def test_cli_rejects_unknown_flags(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["example1", "--colour", "red"])
    assert exc.value.code == 2
    assert "colour" in capsys.readouterr().err
