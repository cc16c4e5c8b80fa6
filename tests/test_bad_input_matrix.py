"""The bad-input matrix: every public constructor and CLI entry, with bad values.

Each case asserts the specific exception type and that the message names the
parameter.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import robust_myopic as rm
from robust_myopic import (
    DimensionError,
    IllConditionedProbesError,
    InvalidParameterError,
    MeshError,
    NonFiniteError,
    UnknownFormulationError,
    UnknownOptionError,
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
from robust_myopic.solvers.sampling import SamplingSolver
from robust_myopic.studies.theory import theorem1_bound

NAN = float("nan")
INF = float("inf")
P2 = rm.MechanicalPredictor([0, 1], [2, 3])


def ctrl(**kw):
    args = dict(goodness=rm.Goodness([rm.TargetDistance([0, 0])], horizon=2.0),
                input_set=rm.InputBox.symmetric(1.0, 2), probes=rm.ProbeDesign.simplex(2, 0.1),
                eps=0.5, predictor=P2)
    args.update(kw)
    return rm.MyopicController(**args)


CASES = [
    # input set and probes
    ("InputBox inverted", lambda: rm.InputBox([1, 1], [0, 2]), InvalidParameterError, "U"),
    ("InputBox empty", lambda: rm.InputBox([], []), DimensionError, "lower"),
    ("InputBox NaN", lambda: rm.InputBox([NAN, 0], [1, 1]), NonFiniteError, "lower"),
    ("InputBox shapes", lambda: rm.InputBox([0], [1, 2]), DimensionError, "same length"),
    ("probe shape", lambda: rm.ProbeDesign(np.zeros((2, 2))), DimensionError, "offsets"),
    ("probe rank", lambda: rm.ProbeDesign([[0, 0], [1, 1], [2, 2]]), IllConditionedProbesError,
     "condition number"),
    ("probe inf", lambda: rm.ProbeDesign([[0, 0], [INF, 0], [0, 1]]), NonFiniteError, "offsets"),
    ("simplex size", lambda: rm.ProbeDesign.simplex(2, -1.0), InvalidParameterError, "size"),
    ("simplex m", lambda: rm.ProbeDesign.simplex(0, 1.0), InvalidParameterError, "m"),
    # learning and prediction
    ("learn eps", lambda: rm.learn(np.zeros((4, 2)), np.eye(3)[:, :2], 0.0),
     InvalidParameterError, "eps"),
    ("learn NaN", lambda: rm.learn(np.full((4, 2), NAN), np.eye(3)[:, :2], 1.0),
     NonFiniteError, "observations"),
    ("learn shape", lambda: rm.learn(np.zeros((3, 2)), np.eye(3)[:, :2], 1.0),
     DimensionError, "observations"),
    ("predictor overlap", lambda: rm.MechanicalPredictor([0, 1], [1, 2]), DimensionError,
     "overlap"),
    ("predictor name", lambda: rm.make_predictor("cubic", [0]), InvalidParameterError,
     "predictor"),
    # goodness and obstacles
    ("tau", lambda: rm.ObstacleRepulsion([0, 0], -1), InvalidParameterError, "tau"),
    ("weight", lambda: rm.TargetDistance([0, 0], weight=0), InvalidParameterError, "weight"),
    ("target NaN", lambda: rm.TargetDistance([NAN, 0]), NonFiniteError, "target"),
    ("horizon", lambda: rm.Goodness([rm.TargetDistance([0, 0])], horizon=-1),
     InvalidParameterError, "horizon"),
    ("margin", lambda: rm.Goodness([rm.TargetDistance([0, 0])], horizon=1, margin=-1),
     InvalidParameterError, "margin"),
    ("constraint", lambda: rm.Goodness([rm.TargetDistance([0, 0])], horizon=1,
                                       constraint="maybe"), InvalidParameterError, "constraint"),
    ("landing t_max", lambda: rm.goodness.LandingTerm([0, 0], [0, 1], 0.0),
     InvalidParameterError, "t_max"),
    ("landing normal", lambda: rm.goodness.LandingTerm([0, 0], [0, 0], 10.0),
     InvalidParameterError, "normal"),
    ("ball radius", lambda: rm.Ball([0, 0], -2), InvalidParameterError, "radius"),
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
    ("controller eps", lambda: ctrl(eps=0), InvalidParameterError, "eps"),
    ("controller eps inf", lambda: ctrl(eps=INF), NonFiniteError, "eps"),
    ("controller formulation", lambda: ctrl(formulation="qp"), UnknownFormulationError,
     "formulations"),
    ("controller solver", lambda: ctrl(formulation="box-socp", solver="MOSEK9"),
     UnknownFormulationError, "solver"),
    ("controller options", lambda: ctrl(formulation_options={"grid": 3}), UnknownOptionError,
     "grid"),
    ("controller initial_u", lambda: ctrl(initial_u=[5.0, 0.0]), InvalidParameterError, "U"),
    ("controller passes", lambda: ctrl(horizon_passes=0), InvalidParameterError,
     "horizon_passes"),
    ("controller goodness", lambda: ctrl(goodness="G"), InvalidParameterError, "goodness"),
    ("controller uncertainty", lambda: ctrl(uncertainty=[1.0]), InvalidParameterError,
     "uncertainty"),
    ("sampling option", lambda: SamplingSolver({"grid_budget": 0}), InvalidParameterError,
     "grid_budget"),
    ("sampling time_limit", lambda: SamplingSolver({"time_limit": -1}), InvalidParameterError,
     "time_limit"),
    ("conic option", lambda: rm.make_solver("ellipsoid-sdp", {"passes": 0}),
     InvalidParameterError, "passes"),
    ("conic unknown", lambda: rm.make_solver("box-socp", {"warm": True}), UnknownOptionError,
     "warm"),
    # plants, shapes, gravity, theory
    ("linear A", lambda: LinearSystem(np.zeros((2, 3)), np.zeros((2, 1))), DimensionError, "A"),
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
     InvalidParameterError, "L"),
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


@pytest.mark.parametrize("label, make, error, name", CASES, ids=[c[0] for c in CASES])
def test_bad_value_raises_the_specific_error_naming_the_parameter(label, make, error, name):
    with pytest.raises(error) as info:
        make()
    assert name.lower() in str(info.value).lower(), str(info.value)
    assert isinstance(info.value, rm.RobustMyopicError)
    assert isinstance(info.value, (ValueError, TypeError))


@pytest.mark.parametrize("make", [
    lambda: ctrl(colour=1),
    lambda: rm.Goodness([rm.TargetDistance([0, 0])], horizon=1, colour=1),
    lambda: rm.Ball([0, 0], 1, colour=1),
    lambda: rm.Box([1.0], colour=1),
])
def test_unknown_keywords_are_type_errors_naming_them(make):
    with pytest.raises(TypeError, match="colour"):
        make()


CLI_CASES = [
    (["example1", "--errors", "-2"], "errors"),
    (["example1", "--delta-ratio", "0"], "delta_ratio"),
    (["example1", "--formulation", "lp"], "formulation"),
    (["asteroid", "--errors", "-1"], "errors"),
    (["asteroid", "--formulation", "lp"], "formulation"),
    (["asteroid", "--shape", "/nonexistent/bennu.obj"], "shape file"),
    (["validate", "--instances", "-3"], "instances"),
    (["validate", "--landing-instances", "-1"], "landing_instances"),
    (["validate", "--landing-errors", "-1"], "landing_errors"),
    (["validate", "--formulations", "sampling"], "formulations"),
    (["bench", "--formulations", "lp"], "formulation"),
    (["campaign", "--scenario", "example1", "--runs", "-1"], "runs"),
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
