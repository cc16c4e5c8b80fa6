"""Model memory in the body frame (``SideInformation(rotation=...)``): the ranges against an
independent feasibility check, the truth of a turning unicycle inside them, and bad input."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from robust_myopic import ProbeDesign
from robust_myopic.errors import InvalidParameterError
from robust_myopic.model_memory import WindowCycle, identify, window_samples
from robust_myopic.side_information import SideInformation
from robust_myopic.sim.plant import Unicycle
from robust_myopic.studies.scenarios.unicycle import UNICYCLE

EPS = 1.5
PLAIN = SideInformation(0.0, [[0.0, 1.0], [0.0, 0.0]], blocks=[[0, 1], [2]])
LEARNED = np.array([True, True, False])


def _turning_window(rng, radii, cycles, base=(0.8, 0.0), lookahead=12.0):
    """``cycles`` probing cycles of a unicycle about ``base`` (plus a random turn each cycle),
    observed with uniform errors of ``radii``; the window, the true latest state and this
    cycle's probe inputs."""
    plant, probes = Unicycle(lookahead), ProbeDesign.simplex(2, 0.8)
    x = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    out, y_last = [], None
    for _ in range(cycles):
        W = probes.inputs(np.asarray(base) + rng.uniform(-0.3, 0.3, 2))
        X = [x.copy()]
        for w in W:
            x = plant.propagate(x, w, EPS, 4)[-1]
            X.append(x.copy())
        Y = np.array(X) + rng.uniform(-1, 1, (len(X), 3)) * radii
        if y_last is not None:
            Y[0] = y_last
        y_last = Y[-1]
        out.append(WindowCycle(W, Y - radii, Y + radii))
    return out, x, out[-1].inputs, plant


@pytest.mark.parametrize("radii", [(0.6, 0.6, 0.01), (0.001, 0.001, 0.02)])
def test_the_truth_of_a_turning_unicycle_is_inside_and_narrower_than_the_plain_window(
        rng, radii):
    """The true rates ``R(θ_N) w_j`` (the plant's derivative at the true latest state) and the
    true latest position are inside the body-frame ranges in every window; the plain window
    (the heading's change as a learning error) is sound too but wider (with GPS-like noise
    0.58–0.74 of it, 0.66 on average). With positions known to 1 mm the headings' error is
    what the constraint's slack must cover (without it the truth leaves the ranges)."""
    radii = np.array(radii)
    ratios = []
    for _ in range(8):
        cycles, x_true, probes, plant = _turning_window(rng, radii, 8)
        turned = identify(cycles, EPS, LEARNED, UNICYCLE)
        plain = identify(cycles, EPS, LEARNED, PLAIN)
        assert turned.status == plain.status == "identified"
        truth = np.array([plant.derivative(x_true, w)[:2] for w in probes])
        for got in (turned, plain):
            assert np.all(got.rate_lower[:, :2] <= truth + 1e-9)
            assert np.all(truth <= got.rate_upper[:, :2] + 1e-9)
            assert np.all(got.latest_lower[:2] <= x_true[:2] + 1e-9)
            assert np.all(x_true[:2] <= got.latest_upper[:2] + 1e-9)
        ratios.append(float(np.mean(turned.rate_upper[:, :2] - turned.rate_lower[:, :2])
                            / np.mean(plain.rate_upper[:, :2] - plain.rate_lower[:, :2])))
    assert max(ratios) < 0.85 and np.mean(ratios) < 0.75


def _feasible(cycles, j, i, value):
    """Independent check (cvxpy + Clarabel, headings known exactly): is there a window
    trajectory and a body-frame model ``h(w) = a + B w`` with ``[R(θ_N) h(w_j)]_i = value``?"""
    inputs, lo, hi = window_samples(cycles)
    N, m = inputs.shape
    th = lo[:, 2]
    a, B, p = cp.Variable(2), cp.Variable((2, m)), cp.Variable((N + 1, 2))
    cons = [p >= lo[:, :2], p <= hi[:, :2]]
    for k in range(N):
        mk, dk = 0.5 * (th[k] + th[k + 1]), th[k + 1] - th[k]
        rot = np.array([[np.cos(mk), -np.sin(mk)], [np.sin(mk), np.cos(mk)]])
        sinc = np.sinc(dk / (2 * np.pi))
        cons.append(p[k + 1] - p[k] == EPS * sinc * rot @ (a + B @ inputs[k]))
    c, s = np.cos(th[-1]), np.sin(th[-1])
    world = np.array([[c, -s], [s, c]])[i]
    cons.append(world @ (a + B @ cycles[-1].inputs[j]) == value)
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver=cp.CLARABEL)
    return prob.status in ("optimal", "optimal_inaccurate")


def test_the_ranges_are_the_extremes_of_the_feasible_models(rng):
    """Headings observed exactly (radius 0): the displacement is exactly
    ``ε sinc(Δ/2) R(m) h(w)``, so the ranges are the extremes of the models an independent
    feasibility problem admits."""
    cycles, _, _, _ = _turning_window(rng, np.array([0.4, 0.4, 0.0]), 3)
    mset = identify(cycles, EPS, LEARNED, UNICYCLE)
    assert mset.status == "identified"
    for i in (0, 1):
        for j in range(3):
            lo, hi = mset.rate_lower[j, i], mset.rate_upper[j, i]
            width = hi - lo
            assert width > 1e-3
            assert _feasible(cycles, j, i, lo + 1e-3 * width)
            assert _feasible(cycles, j, i, hi - 1e-3 * width)
            assert not _feasible(cycles, j, i, lo - 1e-2 * width - 1e-6)
            assert not _feasible(cycles, j, i, hi + 1e-2 * width + 1e-6)


def test_a_plant_that_does_not_turn_its_velocity_empties_the_set(rng):
    """The claim is checked by the data: a unicycle window whose heading is reported negated
    (as if ``ṗ = R(-θ) h``) admits no body-frame model once it has turned."""
    cycles, _, _, _ = _turning_window(rng, np.array([0.05, 0.05, 0.0]), 6, base=(1.5, 0.8))
    mirrored = [WindowCycle(c.inputs, np.column_stack([c.lower[:, :2], -c.upper[:, 2]]),
                            np.column_stack([c.upper[:, :2], -c.lower[:, 2]])) for c in cycles]
    assert identify(cycles, EPS, LEARNED, UNICYCLE).status == "identified"
    assert identify(mirrored, EPS, LEARNED, UNICYCLE).status == "empty"


@pytest.mark.parametrize("rotation, match", [
    ((0, 1), "three distinct state indices"),
    ((0, 0, 2), "three distinct state indices"),
    ((0, 1, 3), "three distinct state indices"),
    (("a", 1, 2), "three state indices"),
])
def test_bad_rotation_names_the_fix(rotation, match):
    with pytest.raises(InvalidParameterError, match=match):
        SideInformation(0.0, [[0.0, 1.0], [0.0, 0.0]], blocks=[[0, 1], [2]], rotation=rotation)


def test_a_heading_that_depends_on_the_state_is_refused():
    with pytest.raises(InvalidParameterError, match="own block with zero rows"):
        SideInformation(0.0, [[0.0, 1.0], [0.5, 0.0]], blocks=[[0, 1], [2]], rotation=(0, 1, 2))
    with pytest.raises(InvalidParameterError, match="own block with zero rows"):
        SideInformation(0.1, 1.0, n_states=3, rotation=(0, 1, 2))
