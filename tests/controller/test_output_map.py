"""Output maps: the certified output set against brute force, the controller and the run."""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np
import pytest

from robust_myopic import (
    Ball,
    Box,
    DimensionError,
    Ellipsoid,
    FirstOrderPredictor,
    Goodness,
    ImageSet,
    InputBox,
    InvalidParameterError,
    MechanicalPredictor,
    MyopicController,
    NonFiniteError,
    OutputMap,
    ProbeDesign,
    TargetDistance,
    UniformNoise,
    load_run,
    run_closed_loop,
)
from robust_myopic.sim.plant import ControlAffineSystem, LinearSystem
from robust_myopic.studies.audit import audit_run

L = 2.0
DISK = Ball([5.0, 1.8], 1.0)


def _ahead(curvature: float | np.ndarray | None = None) -> OutputMap:
    """The point ``L`` ahead of a unicycle's axle; its exact entrywise Hessian bound."""
    if curvature is None:
        curvature = np.zeros((2, 3, 3))
        curvature[:, 2, 2] = L
    return OutputMap(lambda x: np.array([x[0] + L * np.cos(x[2]), x[1] + L * np.sin(x[2])]),
                     lambda x: np.array([[1.0, 0.0, -L * np.sin(x[2])],
                                         [0.0, 1.0, L * np.cos(x[2])]]),
                     n_states=3, n_outputs=2, curvature=curvature)


def _perturbations(radii: np.ndarray, n: int, seed: int) -> np.ndarray:
    """Every vertex of the box and ``n`` uniform points inside it."""
    vertices = np.array(list(itertools.product(*[(-r, r) for r in radii])))
    rng = np.random.default_rng(seed)
    return np.vstack([vertices, rng.uniform(-radii, radii, (n, radii.size))])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_true_output_perturbations_lie_in_the_image_set(seed: int) -> None:
    """``h(x̂ + d) - h(x̂)`` for every vertex and 150 points of the state box is in the set;
    without the remainder (curvature 0, wrong for this map) a vertex falls outside."""
    rng = np.random.default_rng(seed)
    x_hat = np.array([rng.normal(), rng.normal(), rng.uniform(-np.pi, np.pi)])
    radii = np.array([0.3, 0.2, 0.35])  # a large heading error: the curvature matters
    omap = _ahead()
    image = omap.image(Box(radii), x_hat[None])
    h0 = omap.outputs(x_hat[None])[0]
    dys = [omap.outputs((x_hat + d)[None])[0] - h0 for d in _perturbations(radii, 150, seed)]
    assert all(image.contains(dy[None]) for dy in dys)
    flat = _ahead(0.0).image(Box(radii), x_hat[None])
    assert not all(flat.contains(dy[None]) for dy in dys[:8])


def test_an_ellipsoid_state_set_maps_to_a_curved_output_set() -> None:
    """A ball of states keeps its block (a curved set, not a box): points of the ball map
    inside; a corner of the bounding box of the image is outside it."""
    x_hat = np.array([[0.5, -0.2, 0.9]])
    omap = _ahead()
    image = omap.image(Ellipsoid.ball(0.2, 3), x_hat)
    gen = image.generator(2, 1)
    assert gen.blocks[0] == 3 and not gen.is_box
    rng = np.random.default_rng(4)
    h0 = omap.outputs(x_hat)[0]
    for _ in range(60):
        d = rng.normal(size=3)
        d *= 0.2 * rng.uniform() ** (1 / 3) / np.linalg.norm(d)
        assert image.contains((omap.outputs(x_hat + d)[0] - h0)[None])
    corner = image.sample_bounds(2)  # a corner of the bounding box: outside an ellipse
    assert not image.contains(corner[None])


def test_sample_bounds_equal_the_box_support_plus_remainder() -> None:
    """Per output: ``Σ_j |J_ij| r_j + L r_θ² / 2`` (the support of a box image, by hand)."""
    x_hat = np.array([[0.0, 0.0, 0.4], [1.0, 2.0, -1.1], [3.0, 0.5, 2.5]])
    radii = np.array([0.1, 0.2, 0.05])
    image = _ahead().image(Box(radii), x_hat)
    J = _ahead().jacobians(x_hat)
    expected = (np.abs(J) @ radii).max(axis=0) + 0.5 * L * radii[2] ** 2
    np.testing.assert_allclose(image.sample_bounds(2), expected, rtol=1e-12)
    gen = image.generator(2, 3)
    assert gen.T.shape == (6, 9 + 6) and gen.is_box  # 3 samples x 3 states, 3 x 2 remainders


def test_a_scalar_curvature_bounds_by_the_norm() -> None:
    """A scalar ``c`` gives ``c ‖b‖² / 2`` for every output."""
    omap = _ahead(L)
    np.testing.assert_allclose(omap.remainder(np.array([0.1, 0.2, 0.3])), 0.5 * L * 0.14)


def test_identity_output_map_makes_the_same_decisions() -> None:
    """Steering every state component through the identity map is steering the state: the
    same inputs, cycle by cycle, as a controller without a map (robust, box-socp)."""
    plant = LinearSystem(np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]]),
                         np.vstack([np.zeros((2, 2)), np.eye(2)]))

    def controller(omap: OutputMap | None) -> MyopicController:
        return MyopicController(
            Goodness([TargetDistance([5.0, 1.0])], horizon=3.0, obstacle=Ball([2.5, 0.4], 0.8)),
            InputBox.symmetric(1.0, 2), ProbeDesign.simplex(2, 0.2), 0.5,
            MechanicalPredictor([0, 1], [2, 3]), formulation="box-socp",
            uncertainty=Box([0.02, 0.02, 0.01, 0.01]), output_map=omap)

    runs = [run_closed_loop(plant, controller(omap), np.zeros(4), 6, position_index=[0, 1],
                            target=[5.0, 1.0], obstacle=Ball([2.5, 0.4], 0.8),
                            observation=UniformNoise([0.02, 0.02, 0.01, 0.01], seed=1))
            for omap in (None, OutputMap.components(range(4), 4))]
    np.testing.assert_allclose([c.u for c in runs[1].cycles], [c.u for c in runs[0].cycles],
                               atol=1e-9)
    assert all(c.errors_in_set for c in runs[1].cycles)


def _axle() -> ControlAffineSystem:
    return ControlAffineSystem(
        lambda x: np.zeros(3),
        lambda x: np.array([[np.cos(x[2]), 0.0], [np.sin(x[2]), 0.0], [0.0, 1.0]]), 3, 2)


def _look_ahead_run(cycles: int = 5) -> tuple[object, MyopicController]:
    ctrl = MyopicController(
        Goodness([TargetDistance([10.0, 0.0])], horizon=4.0, obstacle=DISK),
        InputBox([-0.5, -0.3], [1.5, 0.3]),
        ProbeDesign(ProbeDesign.simplex(2, 1.0).offsets * [0.5, 0.1]), 1.0,
        FirstOrderPredictor([0, 1]), formulation="box-socp",
        uncertainty=Box([0.03, 0.03, 0.005]), output_map=_ahead(), initial_u=[0.0, 0.0])
    rec = run_closed_loop(_axle(), ctrl, np.zeros(3), cycles, position_index=[0, 1],
                          target=[10.0, 0.0], obstacle=DISK,
                          observation=UniformNoise([0.03, 0.03, 0.005]),
                          fine_steps=4)
    return rec, ctrl


def test_the_run_judges_and_records_the_outputs(tmp_path: Path) -> None:
    """The record's positions are ``h`` of the true states (the point ahead, not the axle);
    the realised output errors are in every cycle's set; the audit maps the truth the same
    way; the outputs survive a save and a load."""
    rec, ctrl = _look_ahead_run()
    assert rec.outputs is not None and rec.observed_outputs is not None
    np.testing.assert_allclose(rec.positions, _ahead().outputs(rec.states), atol=1e-12)
    assert rec.final_distance == pytest.approx(np.linalg.norm(rec.positions[-1] - [10.0, 0.0]))
    assert all(c.errors_in_set for c in rec.cycles)
    assert rec.parameters["output_map"]["n_outputs"] == 2
    audit = audit_run(rec, _axle(), output_map=ctrl.output_map)
    assert len(audit.cycles) == len(rec.cycles)
    assert all(c.flown_points > 0 for c in audit.cycles[:-1])  # (the last is not flown yet)
    with pytest.raises(InvalidParameterError, match="output_map="):
        audit_run(rec, _axle())
    rec.save(tmp_path, "run")
    back = load_run(tmp_path, "run")
    assert back.outputs is not None
    np.testing.assert_allclose(back.positions, rec.positions)


def test_check_jacobian_finds_a_wrong_derivative() -> None:
    assert _ahead().check_jacobian([0.3, -1.0, 0.8]) < 1e-6
    wrong = OutputMap(lambda x: np.array([x[0] + np.cos(x[2])]),
                      lambda x: np.array([[1.0, 0.0, np.sin(x[2])]]), n_states=3, n_outputs=1)
    with pytest.raises(InvalidParameterError, match="central differences"):
        wrong.check_jacobian([0.0, 0.0, 0.8])


def test_bad_output_maps_are_rejected() -> None:
    J = lambda x: np.eye(2)  # noqa: E731
    with pytest.raises(InvalidParameterError, match="function must be a function"):
        OutputMap("h", J, n_states=2, n_outputs=2)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="curvature must be >= 0"):
        OutputMap(lambda x: x, J, n_states=2, n_outputs=2, curvature=-1.0)
    with pytest.raises(NonFiniteError, match="curvature must be finite"):
        OutputMap(lambda x: x, J, n_states=2, n_outputs=2, curvature=np.inf)
    with pytest.raises(DimensionError, match=r"curvature must be a scalar or of shape \(2, 2, 2\)"):
        OutputMap(lambda x: x, J, n_states=2, n_outputs=2, curvature=np.ones((2, 2)))
    with pytest.raises(DimensionError, match="function returned shape"):
        OutputMap(lambda x: x[:1], J, n_states=2, n_outputs=2).outputs(np.zeros((1, 2)))
    with pytest.raises(DimensionError, match="jacobian returned shape"):
        OutputMap(lambda x: x, lambda x: np.eye(3), n_states=2, n_outputs=2).jacobians(
            np.zeros((1, 2)))
    with pytest.raises(NonFiniteError, match="function returned NaN"):
        OutputMap(lambda x: np.full(2, np.nan), J, n_states=2, n_outputs=2).outputs(
            np.zeros((1, 2)))
    with pytest.raises(DimensionError, match="indices must be state indices"):
        OutputMap.components([0, 3], 3)
    with pytest.raises(DimensionError, match="jacobians must be"):
        ImageSet(Box([0.1, 0.1]), np.zeros((2, 2)), np.zeros(2))


def test_the_controller_rejects_what_an_output_map_does_not_go_with() -> None:
    args = (Goodness([TargetDistance([1.0, 0.0])], horizon=2.0), InputBox.symmetric(1.0, 2),
            ProbeDesign.simplex(2, 0.2), 0.5, FirstOrderPredictor([0, 1]))
    with pytest.raises(InvalidParameterError, match="output_map must be an OutputMap"):
        MyopicController(*args, output_map="ahead")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="memory=True, model_window > 1"):
        MyopicController(*args, uncertainty=Box([0.1, 0.1, 0.01]), output_map=_ahead(),
                         memory=True, model_window=3)
    ctrl = MyopicController(*args, output_map=_ahead())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(DimensionError, match="output map reads 3 states but the plant has 4"):
            run_closed_loop(LinearSystem(np.zeros((4, 4)), np.ones((4, 2))), ctrl, np.zeros(4),
                            2, position_index=[0, 1], target=[1.0, 0.0])
